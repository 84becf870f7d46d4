"""Camera backends: `sim` renders the scenario from the sensor head (speer_sim's renderer, the one
launcher module allowed to import the simulator) and `v4l2` grabs frames with OpenCV VideoCapture.

`grab(now_s)` never blocks the node: the sim backend renders in a worker thread (a 640 x 480 render
takes seconds) and hands out the finished frame; v4l2 reads one frame, and a lost device raises
BackendError once, then reopens with backoff.
"""

from __future__ import annotations

import threading
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from speer_common.backend import BackendRegistry
from speer_common.errors import BackendError
from speer_launcher.drivers.sf11.backends import Backoff

Frame = NDArray[np.uint8]  # H x W (mono8) or H x W x 3 (bgr8)


class CameraBackend(Protocol):
    def configure(self) -> None: ...
    def activate(self) -> None: ...
    def deactivate(self) -> None: ...
    def close(self) -> None: ...
    def grab(self, now_s: float) -> Frame | None: ...


REGISTRY: BackendRegistry[CameraBackend] = BackendRegistry("camera")


class SimCamera:
    """The scenario rendered from the scenario's sensor head at its survey pointing (Lambertian sun
    shading, cast shadows); rendered once (the pit does not change while the rover waits), again
    after `rerender()`. Fault knobs: black (lens cap), saturated (sun in view)."""

    def __init__(self, scenario: str, width: int, height: int, fault: str = "none") -> None:
        self.scenario, self.width, self.height, self.fault = scenario, width, height, fault
        self._frame: Frame | None = None
        self._thread: threading.Thread | None = None
        self.error = ""

    def configure(self) -> None:
        from speer_sim.world import scenario as sc_mod

        try:
            self._sc = sc_mod.load(self.scenario)
        except sc_mod.ScenarioError as exc:
            raise BackendError(str(exc), retriable=False) from None

    def activate(self) -> None:
        self.rerender()

    def rerender(self) -> None:
        if self._thread is not None and self._thread.is_alive():
            return
        self._thread = threading.Thread(target=self._render, name="sim_camera_render", daemon=True)
        self._thread.start()

    def _render(self) -> None:
        from speer_sim.sensors.camera_render import CameraIntrinsics, render

        sc, head = self._sc, self._sc.sensor_head
        k = CameraIntrinsics.imx219(self.width, self.height)
        img = render(sc.terrain(), head.camera_origin(), head.survey_pan_rad, head.survey_tilt_rad,
                     sc.sun_direction(), k)
        self._frame = np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8)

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

    def deactivate(self) -> None:
        pass

    def close(self) -> None:
        pass


class V4l2Camera:
    """A V4L2 device through OpenCV (the Pi camera on Ubuntu 24.04 without libcamera: HARDWARE.md)."""

    def __init__(self, device: str, width: int, height: int, backoff: Backoff | None = None,
                 capture_factory: Any = None) -> None:
        self.device, self.width, self.height = device, width, height
        self.backoff = backoff or Backoff(0.5, 10.0)
        self._factory = capture_factory
        self._cap: Any = None
        self.reconnects = 0

    def _open(self) -> None:
        import cv2

        src: Any = int(self.device) if self.device.isdigit() else self.device
        cap = self._factory(src) if self._factory else cv2.VideoCapture(src, cv2.CAP_V4L2)
        if not cap.isOpened():
            raise BackendError(f"cannot open camera {self.device}", retriable=True)
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
        self._cap = cap

    def configure(self) -> None:
        self._open()

    def activate(self) -> None:
        pass

    def grab(self, now_s: float) -> Frame | None:
        if self._cap is None:
            if not self.backoff.due(now_s):
                return None
            try:
                self._open()
            except BackendError:
                self.backoff.failed(now_s)
                raise
            self.backoff.succeeded()
            self.reconnects += 1
        ok, frame = self._cap.read()
        if not ok or frame is None:
            self.close()
            self.backoff.failed(now_s)
            raise BackendError(f"camera {self.device}: no frame (device lost?)", retriable=True)
        if frame.shape[1] != self.width or frame.shape[0] != self.height:
            import cv2

            frame = cv2.resize(frame, (self.width, self.height), interpolation=cv2.INTER_AREA)
        return np.ascontiguousarray(frame, dtype=np.uint8)

    def deactivate(self) -> None:
        pass

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


REGISTRY.register("sim")(SimCamera)
REGISTRY.register("v4l2")(V4l2Camera)
