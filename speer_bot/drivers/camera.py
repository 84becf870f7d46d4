"""Camera backends: `sim` (speer_sim/sensors/camera_render.py from the bot's true pose) and `v4l2`
(OpenCV VideoCapture on a device path; HARDWARE.md: libcamera is not a given on Ubuntu 24.04).

`read()` returns a BGR8 frame or None (no new frame). The bot's cameras look along body -z, the
thruster's side, which faces the floor during the burn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from speer_common.backend import BackendRegistry
from speer_common.errors import BackendError

Frame = NDArray[np.uint8]


class CameraBackend(Protocol):
    def configure(self) -> None: ...

    def activate(self) -> None: ...

    def deactivate(self) -> None: ...

    def close(self) -> None: ...

    def read(self) -> Frame | None: ...


CAMERA_BACKENDS: BackendRegistry[CameraBackend] = BackendRegistry("camera")


@dataclass
class SimCamera:
    """Renders the scenario's terrain from the pose the node last heard (`set_pose`: position in
    the terrain frame, attitude quaternion w, x, y, z body -> terrain). Fault knob: `dead`."""

    scenario: str = "test_pit_40m"
    width: int = 160
    height: int = 120
    dead: bool = False
    _sc: Any = None
    _pose: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None

    def configure(self) -> None:
        from speer_sim.world import scenario

        try:
            self._sc = scenario.load(self.scenario)
        except scenario.ScenarioError as exc:
            raise BackendError(str(exc), retriable=False) from exc

    def activate(self) -> None:
        pass

    def deactivate(self) -> None:
        pass

    def close(self) -> None:
        pass

    def set_pose(self, p: NDArray[np.float64], q_wxyz: NDArray[np.float64]) -> None:
        self._pose = (np.asarray(p, dtype=float), np.asarray(q_wxyz, dtype=float))

    def read(self) -> Frame | None:
        if self.dead or self._pose is None or self._sc is None:
            return None
        from speer_sim.dynamics.rigid_body import quat_rotate
        from speer_sim.sensors.camera_render import CameraIntrinsics, render, to_bgr8

        p, q = self._pose
        d = quat_rotate(q[None, :], np.array([[0.0, 0.0, -1.0]]))[0]
        yaw, pitch = math.atan2(d[1], d[0]), math.asin(float(np.clip(d[2], -1.0, 1.0)))
        img = render(
            self._sc.terrain(),
            p,
            yaw,
            pitch,
            self._sc.sun_direction(),
            CameraIntrinsics.imx219(self.width, self.height),
        )
        return to_bgr8(img)


@dataclass
class V4l2Camera:
    device: str = "/dev/video0"
    width: int = 640
    height: int = 480
    _cap: Any = None

    def configure(self) -> None:
        import cv2

        self._cap = cv2.VideoCapture(self.device, cv2.CAP_V4L2)
        if not self._cap.isOpened():
            raise BackendError(f"camera {self.device} did not open", retriable=True)
        self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
        self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)

    def activate(self) -> None:
        pass

    def deactivate(self) -> None:
        pass

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None

    def read(self) -> Frame | None:
        if self._cap is None:
            raise BackendError("camera not configured", retriable=False)
        ok, frame = self._cap.read()
        return frame if ok else None


@CAMERA_BACKENDS.register("sim")
def _sim(scenario: str = "test_pit_40m", width: int = 160, height: int = 120, **_: Any) -> CameraBackend:
    return SimCamera(scenario=scenario, width=width, height=height)


@CAMERA_BACKENDS.register("v4l2")
def _v4l2(device: str = "/dev/video0", width: int = 640, height: int = 480, **_: Any) -> CameraBackend:
    return V4l2Camera(device=device, width=width, height=height)
