"""Pinhole camera intrinsics: the Pi Camera v2 (IMX219) from config/camera.yaml at any output
resolution, and CameraInfo files (ROS camera_info YAML/JSON) read with a reason on bad input.

The IMX219 (HARDWARE.md): 3280 x 2464 px of 1.12 um, 3.04 mm focal length: f = 2714 px at full
width, scaled with the output resolution (binning keeps the field of view).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from speer_common.config_files import read_yaml
from speer_common.paths import config_dir
from speer_common.plan import InputError


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        ok_size = isinstance(self.width, int) and isinstance(self.height, int) and self.width > 0 and self.height > 0
        if not ok_size:
            raise InputError(f"camera info: image size {self.width} x {self.height} must be positive integers")
        for name in ("fx", "fy"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise InputError(f"camera info: focal length {name}={v} must be finite and > 0")
        for name in ("cx", "cy"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"camera info: principal point {name} must be finite")

    def k(self) -> list[float]:
        """Row-major 3x3 camera matrix (sensor_msgs/CameraInfo.k)."""
        return [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0]

    def scaled(self, width: int, height: int) -> Intrinsics:
        sx, sy = width / self.width, height / self.height
        cx, cy = (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5  # pixel centres scale about the edge
        return Intrinsics(width, height, self.fx * sx, self.fy * sy, cx, cy)


def imx219(width: int, height: int, path: str | Path | None = None) -> Intrinsics:
    """Pi Camera v2 intrinsics at width x height from config/camera.yaml (sensor and lens)."""
    p = Path(path) if path else config_dir() / "camera.yaml"
    d = read_yaml(p)
    try:
        sw, sh = int(d["sensor_width_px"]), int(d["sensor_height_px"])
        f_px = float(d["focal_length_mm"]) * 1e-3 / (float(d["pixel_size_um"]) * 1e-6)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{p}: sensor_width_px, sensor_height_px, focal_length_mm, pixel_size_um: {exc}") from None
    full = Intrinsics(sw, sh, f_px, f_px, (sw - 1) / 2.0, (sh - 1) / 2.0)
    return full.scaled(width, height)


def from_camera_info(data: Any, where: str = "camera info") -> Intrinsics:
    """From a sensor_msgs/CameraInfo-like mapping: {width, height, k: [9]} (message fields) or the
    camera_info_manager YAML {image_width, image_height, camera_matrix: {data: [9]}}."""
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a mapping")
    try:
        if "k" in data or "K" in data:
            w, h, k = data["width"], data["height"], data["k"] if "k" in data else data["K"]
        else:
            w, h, k = data["image_width"], data["image_height"], data["camera_matrix"]["data"]
        k = [float(v) for v in k]
        if len(k) != 9:
            raise ValueError(f"camera matrix needs 9 numbers, got {len(k)}")
        return Intrinsics(int(w), int(h), k[0], k[4], k[2], k[5])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{where}: {type(exc).__name__}: {exc}") from None
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def load_camera_info(path: str | Path) -> Intrinsics:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"camera info {p}: cannot read: {exc.strerror}") from None
    try:
        data = json.loads(text) if p.suffix == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise InputError(f"camera info {p}: not valid {'JSON' if p.suffix == '.json' else 'YAML'}: {exc}") from None
    return from_camera_info(data, f"camera info {p}")


def to_camera_info_dict(k: Intrinsics, frame_id: str = "camera") -> dict[str, Any]:
    """The CameraInfo fields as a plain mapping (what --camera-info reads back)."""
    return {"frame_id": frame_id, "width": k.width, "height": k.height, "distortion_model": "plumb_bob",
            "d": [0.0] * 5, "k": k.k(), "r": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
            "p": [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0]}
