"""The sensor head: where the camera and the rangefinder sit on the launcher, and where they look.

Why it exists: from a sensor at the tube exit 5 m back from the lip the floor of a 40 m pit is
hidden (the ray to the site meets the ground 0.54 m out). The rover parks with its front at the
lip instead, and the camera and the SF11 sit on a pan-tilt head at the top of a short mast beside
the tube (beside, not in front: the bot's trajectory must not meet the mast). From 0.3 m behind the
lip and 2 m above the tube exit, the floor of a pit D deep is visible from about 0.3 (D + 2) / 2 m
past the lip on (6 m for 40 m, 16 m for 105 m), so every shipped scenario's site is in view.

Frames (REP 103). Launch frame L: origin at the tube exit, x toward the pit (the rover's azimuth),
y left, z up. Head frame H: origin at the pan-tilt centre (`position_m` in L), x along the head's
boresight, y left, z up; at pan = tilt = 0 it is parallel to L. R_LH = Rz(pan) Ry(-tilt), so tilt is
the boresight's elevation (below the horizon < 0) and pan its azimuth (left > 0).
The rangefinder's optical origin is `rangefinder_offset_m` in H (0: at the pan-tilt centre) and its
beam points along `rangefinder_alignment_rad` = (yaw, pitch) off the head's x (a calibration: the
beam's spot in a camera image). The camera's centre is `camera_offset_m` in H; its optical frame
(x right, y down, z forward, as sensor_msgs/CameraInfo) is turned by `camera_alignment_rad` =
(yaw, pitch, roll) off the head's boresight. The camera images at the survey pointing; the
rangefinder is pointed at a chosen site by the pan-tilt (`point_at`), its encoders known to
`pointing_sigma_rad`.

Pure: numpy and the config reader only (the simulated world, Monte Carlo and the launcher's nodes
all load one file, config/sensor_head.yaml; a scenario may override fields for a trade study).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from speer_common.config_files import read_yaml
from speer_common.paths import config_dir
from speer_common.plan import InputError

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]

# optical (x right, y down, z forward) -> head-like (x forward, y left, z up); columns are the optical axes
_OPTICAL_TO_HEAD = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def rot_x(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def bearing(direction: FloatArray) -> tuple[float, float]:
    """(azimuth, elevation) of a direction in L: azimuth left of +x > 0, elevation above horizon > 0."""
    d = np.asarray(direction, dtype=float)
    return math.atan2(float(d[1]), float(d[0])), math.atan2(float(d[2]), math.hypot(float(d[0]), float(d[1])))


def unit_from_bearing(azimuth_rad: float, elevation_rad: float) -> FloatArray:
    ce = math.cos(elevation_rad)
    return np.array([ce * math.cos(azimuth_rad), ce * math.sin(azimuth_rad), math.sin(elevation_rad)])


@dataclass(frozen=True)
class SensorHead:
    """Pose of the pan-tilt sensor head on the launcher (see the module docstring for frames)."""

    position_m: Vec3  # pan-tilt centre in L, m
    survey_pan_rad: float  # where the camera looks when it images the pit
    survey_tilt_rad: float
    pan_limits_rad: tuple[float, float]
    tilt_limits_rad: tuple[float, float]
    pointing_sigma_rad: float  # 1-sigma of the pan/tilt encoders
    rangefinder_offset_m: Vec3  # in H
    rangefinder_alignment_rad: tuple[float, float]  # (yaw, pitch) of the beam in H
    camera_offset_m: Vec3  # in H
    camera_alignment_rad: Vec3  # (yaw, pitch, roll) of the optical axis in H

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            vals = v if isinstance(v, tuple) else (v,)
            if not all(isinstance(x, float | int) and math.isfinite(x) for x in vals):
                raise InputError(f"sensor head: {f.name} must be finite numbers, got {v!r}")
        for name in ("pan_limits_rad", "tilt_limits_rad"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise InputError(f"sensor head: {name} must be [min, max] with min < max, got {[lo, hi]}")
        if not (-math.pi / 2 - 1e-3 <= self.tilt_limits_rad[0] and self.tilt_limits_rad[1] <= math.pi / 2 + 1e-3):
            raise InputError(f"sensor head: tilt_limits_rad {list(self.tilt_limits_rad)} beyond +-pi/2")
        if self.pointing_sigma_rad < 0:
            raise InputError(f"sensor head: pointing_sigma_rad must be >= 0, got {self.pointing_sigma_rad}")

    # --- rotations ------------------------------------------------------------------------------
    @staticmethod
    def head_rotation(pan_rad: float, tilt_rad: float) -> FloatArray:
        """R_LH: head-frame vectors into the launch frame."""
        return rot_z(pan_rad) @ rot_y(-tilt_rad)

    def camera_rotation(self, pan_rad: float | None = None, tilt_rad: float | None = None) -> FloatArray:
        """R_LC: optical-frame vectors (x right, y down, z forward) into the launch frame."""
        yaw, pitch, roll = self.camera_alignment_rad
        r_lh = self.head_rotation(*self._pointing(pan_rad, tilt_rad))
        return r_lh @ rot_z(yaw) @ rot_y(-pitch) @ rot_x(roll) @ _OPTICAL_TO_HEAD

    def _pointing(self, pan_rad: float | None, tilt_rad: float | None) -> tuple[float, float]:
        return (
            self.survey_pan_rad if pan_rad is None else pan_rad,
            self.survey_tilt_rad if tilt_rad is None else tilt_rad,
        )

    # --- camera ---------------------------------------------------------------------------------
    def camera_origin(self, pan_rad: float | None = None, tilt_rad: float | None = None) -> FloatArray:
        r_lh = self.head_rotation(*self._pointing(pan_rad, tilt_rad))
        return np.asarray(self.position_m, dtype=float) + r_lh @ np.asarray(self.camera_offset_m, dtype=float)

    def pixel_rays(
        self, u: FloatArray, v: FloatArray, fx: float, fy: float, cx: float, cy: float,
        pan_rad: float | None = None, tilt_rad: float | None = None,
    ) -> FloatArray:
        """Unit rays (..., 3) in L through pixels (u, v) of a pinhole camera (no distortion)."""
        if not (fx > 0 and fy > 0 and math.isfinite(fx) and math.isfinite(fy)):
            raise InputError(f"camera focal lengths must be finite and > 0, got fx={fx}, fy={fy}")
        uu, vv = np.broadcast_arrays(np.asarray(u, dtype=float), np.asarray(v, dtype=float))
        d = np.stack([(uu - cx) / fx, (vv - cy) / fy, np.ones_like(uu)], axis=-1)
        d = d @ self.camera_rotation(pan_rad, tilt_rad).T
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def project(
        self, points: FloatArray, fx: float, fy: float, cx: float, cy: float,
        pan_rad: float | None = None, tilt_rad: float | None = None,
    ) -> FloatArray:
        """Pixels (..., 2) of launch-frame points (..., 3); NaN for points behind the camera."""
        p = np.asarray(points, dtype=float) - self.camera_origin(pan_rad, tilt_rad)
        q = p @ self.camera_rotation(pan_rad, tilt_rad)  # R_LC^T p
        z = q[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack([fx * q[..., 0] / z + cx, fy * q[..., 1] / z + cy], axis=-1)
        return np.where((z > 1e-9)[..., None], uv, np.nan)

    # --- rangefinder ----------------------------------------------------------------------------
    def rangefinder_origin(self, pan_rad: float | None = None, tilt_rad: float | None = None) -> FloatArray:
        r_lh = self.head_rotation(*self._pointing(pan_rad, tilt_rad))
        return np.asarray(self.position_m, dtype=float) + r_lh @ np.asarray(self.rangefinder_offset_m, dtype=float)

    def rangefinder_direction(self, pan_rad: float | None = None, tilt_rad: float | None = None) -> FloatArray:
        yaw, pitch = self.rangefinder_alignment_rad
        return self.head_rotation(*self._pointing(pan_rad, tilt_rad)) @ unit_from_bearing(yaw, pitch)

    def point_at(self, target_m: FloatArray) -> tuple[float, float]:
        """(pan, tilt) that puts the rangefinder's beam through a launch-frame point. Raises
        InputError when the point needs a pointing outside the pan/tilt limits."""
        target = np.asarray(target_m, dtype=float)
        return self._solve_pointing(lambda pan, tilt: bearing(target - self.rangefinder_origin(pan, tilt)))

    def pointing_for(self, azimuth_rad: float, elevation_rad: float) -> tuple[float, float]:
        """(pan, tilt) that points the beam along a launch-frame bearing (InputError beyond the limits)."""
        return self._solve_pointing(lambda _pan, _tilt: (azimuth_rad, elevation_rad))

    def _solve_pointing(self, wanted: Callable[[float, float], tuple[float, float]]) -> tuple[float, float]:
        az, el = wanted(0.0, 0.0)
        pan, tilt = az - self.rangefinder_alignment_rad[0], el - self.rangefinder_alignment_rad[1]
        for _ in range(8):  # the alignment and the offset turn with the head: a few corrections
            a_az, a_el = bearing(self.rangefinder_direction(pan, tilt))
            t_az, t_el = wanted(pan, tilt)
            d_az = math.remainder(t_az - a_az, 2 * math.pi)
            pan, tilt = pan + d_az, tilt + (t_el - a_el)
            if abs(d_az) < 1e-12 and abs(t_el - a_el) < 1e-12:
                break
        (plo, phi), (tlo, thi) = self.pan_limits_rad, self.tilt_limits_rad
        if not (plo <= pan <= phi and tlo <= tilt <= thi):
            raise InputError(
                f"pointing pan {math.degrees(pan):.1f} deg, tilt {math.degrees(tilt):.1f} deg is outside the head's "
                f"pan {math.degrees(plo):.1f}..{math.degrees(phi):.1f}, tilt {math.degrees(tlo):.1f}.."
                f"{math.degrees(thi):.1f} deg"
            )
        return pan, tilt

    def point_from_range(self, range_m: float, pan_rad: float, tilt_rad: float) -> FloatArray:
        """Launch-frame point the beam meets at range_m with the head at (pan, tilt)."""
        return self.rangefinder_origin(pan_rad, tilt_rad) + range_m * self.rangefinder_direction(pan_rad, tilt_rad)

    def launch_plane_site(self, range_m: float, elevation_rad: float) -> tuple[float, float]:
        """(x, z) in L of a site in the launch plane (y = 0) measured from the rangefinder's origin
        (pan-tilt centre pointing) at range_m and beam elevation_rad: the rover has turned to the
        site, so only its horizontal distance from the head's vertical axis counts."""
        o = self.rangefinder_origin(0.0, 0.0)
        h = range_m * math.cos(elevation_rad)
        across = h * h - o[1] * o[1]
        if across < 0:
            raise InputError(f"range {range_m} m at elevation {elevation_rad} rad does not reach the launch plane")
        return float(o[0] + math.sqrt(across)), float(o[2] + range_m * math.sin(elevation_rad))

    def with_overrides(self, data: Mapping[str, Any], where: str = "sensor head") -> SensorHead:
        try:
            return replace(self, **_parse(data, where))
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None


_VEC_LEN = {"position_m": 3, "pan_limits_rad": 2, "tilt_limits_rad": 2, "rangefinder_offset_m": 3,
            "rangefinder_alignment_rad": 2, "camera_offset_m": 3, "camera_alignment_rad": 3}


def _parse(data: Mapping[str, Any], where: str) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise InputError(f"{where}: expected a mapping, got {type(data).__name__}")
    known = {f.name for f in fields(SensorHead)}
    unknown = sorted(str(k) for k in data if k not in known)
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})")
    out: dict[str, Any] = {}
    for k, v in data.items():
        n = _VEC_LEN.get(k)
        vals = v if n is not None else [v]
        if not isinstance(vals, list) or (n is not None and len(vals) != n):
            raise InputError(f"{where}: {k}: expected a list of {n} numbers, got {v!r}")
        for x in vals:
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
                raise InputError(f"{where}: {k}: expected finite numbers, got {v!r}")
        out[k] = tuple(float(x) for x in vals) if n is not None else float(v)
    return out


def from_mapping(data: Mapping[str, Any], where: str = "sensor head", *, require_all: bool = True) -> SensorHead:
    """A SensorHead from a YAML mapping; require_all: the hardware file must give every key."""
    values = _parse(data, where)
    if require_all:
        missing = sorted({f.name for f in fields(SensorHead)} - set(values))
        if missing:
            raise InputError(f"{where}: missing key(s) {', '.join(missing)}")
    try:
        return SensorHead(**values)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def default_path() -> Path:
    return config_dir() / "sensor_head.yaml"


def load_sensor_head(path: str | Path | None = None) -> SensorHead:
    """config/sensor_head.yaml (or path); InputError names the file and the key."""
    p = Path(path) if path else default_path()
    return from_mapping(read_yaml(p), str(p))
