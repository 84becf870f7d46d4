"""`sim` sensor-head camera: the scenario rendered from the scenario's sensor head at its survey
pointing (speer_sim/sensors/camera_render.py), in a worker thread (a 640 x 480 render takes
seconds), so `grab` never blocks the node. The head is on the rover: when the rover turns (an
EVENT_SET_AZIMUTH on /sim/actuator_events) the view turns with it and is rendered again, so the
image is always in the launch frame of the heading now, as a real camera's is; a camera started on
a world whose rover was turned (a restarted launcher) renders the world's heading
(/sim/launcher_joints rover_heading), never the scenario's start heading. Parameters this
backend declares: `scenario` (rendered) and the fault knob `fault` (none | black | saturated,
settable at run time)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from speer_common.backend import NoOpLifecycle
from speer_common.errors import BackendError
from speer_common.params import ParamSpec, declare
from speer_launcher.drivers.camera.backends import REGISTRY, CameraBackend, Frame
from speer_sim.backends.world_state import WorldJoints
from speer_sim.sensors import render_cache

WORLD_WAIT_S = 10.0  # wall s: a world that is there but slow to answer; then the start heading is rendered

SIM_SPECS = (
    ParamSpec("scenario", "test_pit_40m", "sim: scenario rendered from its sensor head", read_only=True),
    ParamSpec("fault", "none", "sim fault knob", choices=("none", "black", "saturated")),
)


class SimCamera(NoOpLifecycle):
    """The scenario rendered from the scenario's sensor head at its survey pointing (Lambertian sun
    shading, cast shadows); rendered once (the pit does not change while the rover waits), again
    after `rerender()`. Fault knobs: black (lens cap), saturated (sun in view)."""

    def __init__(self, scenario: str, width: int, height: int, fault: str = "none") -> None:
        self.scenario, self.width, self.height, self.fault = scenario, width, height, fault
        self._frame: Frame | None = None
        self._thread: threading.Thread | None = None
        self.error = ""
        self.azimuth_rad = 0.0  # the rover's heading, terrain frame (the world's EVENT_SET_AZIMUTH)
        self._rendered_azimuth: float | None = None
        # before the first render: the world's heading heard (or no world), else a restarted
        # launcher's first image shows the start heading while its beam goes out at the turned one
        self.world_settled: Callable[[], bool] = lambda: True
        self.world_heading_rad: float | None = None  # the world's, when it told one at start

    def configure(self) -> None:
        from speer_sim.world import scenario as sc_mod

        try:
            self._sc = sc_mod.load(self.scenario)
        except sc_mod.ScenarioError as exc:
            raise BackendError(str(exc), retriable=False) from None
        if self.world_heading_rad is None:
            self.azimuth_rad = self._sc.launcher_pose.azimuth_rad  # where the rover stands at start

    def activate(self) -> None:
        self.rerender()

    def rerender(self) -> None:
        if self._thread is not None and self._thread.is_alive():
            return  # the running render re-checks the heading when it ends
        self._thread = threading.Thread(target=self._render, name="sim_camera_render", daemon=True)
        self._thread.start()

    def turned(self, azimuth_rad: float) -> None:
        """The rover's heading changed: the next frames show the turned view."""
        self.azimuth_rad = float(azimuth_rad)
        if self._thread is not None:  # before activate() the first render takes it
            self.rerender()

    def _render(self) -> None:
        import contextlib
        import math
        import os

        from speer_sim.sensors.camera_render import CameraIntrinsics, render

        if self._frame is not None:  # a re-render after a turn yields to the launcher's loops (per thread);
            with contextlib.suppress(AttributeError, OSError):  # the first is what the mission waits for
                os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 10)
        sc, head = self._sc, self._sc.sensor_head
        k = CameraIntrinsics.imx219(self.width, self.height)
        deadline = time.monotonic() + WORLD_WAIT_S
        while self._frame is None and not self.world_settled() and time.monotonic() < deadline:
            time.sleep(0.05)
        while self._rendered_azimuth != self.azimuth_rad:  # a turn during a render: render again
            az = self.azimuth_rad
            c, s = math.cos(az), math.sin(az)
            o = head.camera_origin()
            origin = np.array([c * o[0] - s * o[1], s * o[0] + c * o[1], o[2]])  # about the tube exit
            args = (origin, head.survey_pan_rad + az, head.survey_tilt_rad, sc.sun_direction(), k)
            frame = render_cache.load(sc, *args)
            if frame is None:
                frame = np.clip(np.round(render(sc.terrain(), *args) * 255.0), 0, 255).astype(np.uint8)
                render_cache.store(sc, *args, frame)
            self._frame = frame
            self._rendered_azimuth = az

    @property
    def ready(self) -> bool:
        return self._frame is not None

    def grab(self, now_s: float) -> Frame | None:
        if self._frame is None:
            return None
        if self.fault == "black":
            return np.zeros_like(self._frame)
        if self.fault == "saturated":
            return np.full_like(self._frame, 255)
        return self._frame.copy()




class _KnobbedCamera(SimCamera):
    """The fault knob read at every grab: a parameter set at run time takes effect on the next frame."""

    def __init__(self, knobs: dict[str, Any], width: int, height: int) -> None:
        super().__init__(str(knobs["scenario"]), width, height, str(knobs["fault"]))
        self.knobs = knobs

    def grab(self, now_s: float) -> Frame | None:
        self.fault = str(self.knobs["fault"])
        return super().grab(now_s)


@REGISTRY.register("sim")
def _sim(*, node: Any, width: int, height: int, **_: Any) -> CameraBackend:
    cam = _KnobbedCamera(declare(node, SIM_SPECS), width, height)
    from speer_msgs.msg import ActuatorEvent

    def on_event(msg: Any) -> None:
        turn = msg.event == ActuatorEvent.EVENT_SET_AZIMUTH and len(msg.value) >= 1 and np.isfinite(msg.value[0])
        if turn and float(msg.value[0]) != cam.azimuth_rad:
            cam.turned(float(msg.value[0]))

    node.create_subscription(ActuatorEvent, "/sim/actuator_events", on_event, 10)

    adopted = threading.Event()

    def adopt(joints: dict[str, tuple[float, float]]) -> None:
        heading = joints.get("rover_heading", (None, 0.0))[0]
        if heading is not None and np.isfinite(heading):
            cam.world_heading_rad = float(heading)
            if float(heading) != cam.azimuth_rad:
                cam.turned(float(heading))
        adopted.set()  # after the heading is set: the first render waits for this

    world = WorldJoints(node, adopt)
    cam.world_settled = lambda: adopted.is_set() or world.waited_out
    return cam
