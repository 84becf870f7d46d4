"""The rangefinder's beam alignment on the sensor head from its spot in the camera's image (pure).

Bench procedure: the SF11's spot on a flat target (card, wall) imaged by the head's camera (the Pi
Camera v2 NoIR sees the 850 nm spot) at several ranges and head pointings; each row is the range
the SF11 read, the spot's centroid pixel, the pan and tilt, and the image size. The model is the
launcher's own (speer_common/sensor_head.py): the beam leaves `rangefinder_offset_m` along
(yaw, pitch) `rangefinder_alignment_rad` in the head frame, the spot at the range read is projected
through the camera's offset, alignment and intrinsics (config/camera.yaml). The fit (scipy's
least_squares) finds (yaw, pitch) minimizing the pixel residuals; its 1-sigma from the Jacobian and
the residuals' scatter. The camera's own alignment is taken as configured: the spot measures the
beam against the camera, not the camera against the launcher (that needs a surveyed target).
Ranges spread over a factor of two or more separate the parallax of the two optics' offsets from
the angle; fewer than MIN_SPOTS spots, or a spot outside its image, are refused.

CSV: range_m, u_px, v_px, pan_deg, tilt_deg, width_px, height_px, and optionally note. Or the graph's
recording of the same procedure (spots_from_recording): the frames and the SF11's readings, the spot
found in each frame, the head held at one pointing the operator states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from speer_common.plan import InputError
from speer_common.sensor_head import SensorHead
from speer_launcher.calibration import csv_rows
from speer_launcher.sensing.camera_model import imx219

FloatArray = NDArray[np.float64]
REQUIRED = ("range_m", "u_px", "v_px", "pan_deg", "tilt_deg", "width_px", "height_px")
MIN_SPOTS = 3
SF11_RANGE_M = (0.2, 120.0)  # the unit's measuring range: a reading outside it is not the card
MAX_ROWS = 5_000
MAX_FILE_BYTES = 1024 * 1024


@dataclass(frozen=True)
class Spots:
    range_m: FloatArray
    uv_px: FloatArray  # (N, 2)
    pan_rad: FloatArray
    tilt_rad: FloatArray
    size_px: list[tuple[int, int]]


@dataclass(frozen=True)
class AlignmentFit:
    yaw_rad: float
    pitch_rad: float
    sigma_rad: tuple[float, float]
    residual_rms_px: float
    residual_max_px: float
    n: int


def read_spots(path: str | Path) -> Spots:
    r, uv, pan, tilt, size = [], [], [], [], []
    for line, row in csv_rows.rows(path, REQUIRED, ("note",), max_rows=MAX_ROWS, max_bytes=MAX_FILE_BYTES,
                                   what="a spot log"):
        vals = {c: csv_rows.cell(row, c, line) for c in REQUIRED}
        w, h = int(vals["width_px"]), int(vals["height_px"])
        if w <= 0 or h <= 0 or w != vals["width_px"] or h != vals["height_px"]:
            raise InputError(f"line {line}: image size {vals['width_px']} x {vals['height_px']} is not whole pixels")
        if not (0.0 <= vals["u_px"] < w and 0.0 <= vals["v_px"] < h):
            raise InputError(f"line {line}: spot ({vals['u_px']}, {vals['v_px']}) outside the {w} x {h} image")
        if not SF11_RANGE_M[0] <= vals["range_m"] <= SF11_RANGE_M[1]:
            raise InputError(f"line {line}: range_m {vals['range_m']} outside the SF11's {SF11_RANGE_M[0]:g}-"
                             f"{SF11_RANGE_M[1]:g} m")
        r.append(vals["range_m"])
        uv.append((vals["u_px"], vals["v_px"]))
        pan.append(math.radians(vals["pan_deg"]))
        tilt.append(math.radians(vals["tilt_deg"]))
        size.append((w, h))
    if len(r) < MIN_SPOTS:
        raise InputError(f"{path}: {len(r)} spot(s); the fit needs at least {MIN_SPOTS}")
    return Spots(np.array(r), np.array(uv), np.array(pan), np.array(tilt), size)


RANGE_WINDOW_S = 0.5  # a frame's range: the SF11's readings within this of its stamp
MIN_READINGS = 3
STEADY_M = 0.15  # their spread (1.4826 MAD) at most this or STEADY_REL of the range: the card held still
STEADY_REL = 0.01


@dataclass(frozen=True)
class RecordedSpots:
    spots: Spots
    frames: int
    skipped: dict[str, int]  # why frames gave no row, with counts


def spots_from_recording(path: str | Path, pan_rad: float, tilt_rad: float) -> RecordedSpots:
    """Spot rows from a bench recording (the graph's MCAP): every camera frame with the spot found
    (spot_image.find_spot) and the rangefinder steady around it (median of its readings within
    RANGE_WINDOW_S), at the head's pan and tilt (the SF11 backend has no pan-tilt: the head is pointed
    by hand and held; the operator says where). Frames without a spot or with the range moving are
    counted by reason, not fatal; fewer than MIN_SPOTS rows are refused with those counts."""
    from collections import Counter

    from speer_launcher import recording
    from speer_launcher.calibration.spot_image import find_spot
    from speer_launcher.sensing.image_codec import image_from_msg

    topics = {"/launcher/range", "/launcher/camera/image_raw"}
    rec = recording.read(path, topics)
    missing = [t for t in sorted(topics) if not rec.get(t)]
    if missing:
        raise InputError(f"{path}: no {', '.join(missing)} in the recording: the spot needs the camera's frames "
                         "and the rangefinder's readings")
    rt = np.array([t for t, _m in rec.get("/launcher/range")])
    rv = np.array([float(m.range) for _t, m in rec.get("/launcher/range")])
    skipped: Counter[str] = Counter()
    r, uv, size = [], [], []
    frames = rec.get("/launcher/camera/image_raw")
    for t, msg in frames:
        near = rv[np.abs(rt - t) <= RANGE_WINDOW_S]
        near = near[np.isfinite(near)]
        if near.size < MIN_READINGS:
            skipped[f"fewer than {MIN_READINGS} range readings around the frame"] += 1
            continue
        med = float(np.median(near))
        spread = 1.4826 * float(np.median(np.abs(near - med)))
        if spread > max(STEADY_M, STEADY_REL * med):
            skipped["range moving"] += 1
            continue
        if not SF11_RANGE_M[0] <= med <= SF11_RANGE_M[1]:
            skipped[f"range outside {SF11_RANGE_M[0]:g}-{SF11_RANGE_M[1]:g} m"] += 1
            continue
        try:
            img = image_from_msg(msg)
            spot = find_spot(img)
        except InputError as exc:
            skipped[str(exc).split(":")[0]] += 1
            continue
        r.append(med)
        uv.append((spot.u_px, spot.v_px))
        size.append((int(msg.width), int(msg.height)))
    if len(r) < MIN_SPOTS:
        why = ", ".join(f"{k} {v}" for k, v in skipped.most_common()) or "none skipped"
        raise InputError(f"{path}: {len(r)} frame(s) with a spot and a steady range of {len(frames)}; the fit needs "
                         f"at least {MIN_SPOTS} ({why})")
    n = len(r)
    spots = Spots(np.array(r), np.array(uv), np.full(n, float(pan_rad)), np.full(n, float(tilt_rad)), size)
    return RecordedSpots(spots, len(frames), dict(skipped))


def predicted(head: SensorHead, s: Spots, camera_path: str | Path | None = None) -> FloatArray:
    out = np.empty((s.range_m.size, 2))
    cams = {wh: imx219(*wh, camera_path) for wh in set(s.size_px)}
    for i in range(s.range_m.size):
        k = cams[s.size_px[i]]
        p = head.point_from_range(float(s.range_m[i]), float(s.pan_rad[i]), float(s.tilt_rad[i]))
        out[i] = head.project(p, k.fx, k.fy, k.cx, k.cy, float(s.pan_rad[i]), float(s.tilt_rad[i]))
    return out


def check_pointings(head: SensorHead, s: Spots) -> None:
    """InputError for a pan or tilt that is not a number inside the head's limits (a CSV row, or the
    pointing an operator stated for a recording)."""
    for name, vals, (lo, hi) in (("pan", s.pan_rad, head.pan_limits_rad), ("tilt", s.tilt_rad, head.tilt_limits_rad)):
        bad = ~(np.isfinite(vals) & (vals >= lo - 1e-9) & (vals <= hi + 1e-9))
        if np.any(bad):
            i = int(np.argmax(bad))
            raise InputError(f"spot {i + 1}: {name} {math.degrees(float(vals[i])):g} deg outside the head's "
                             f"{math.degrees(lo):g}..{math.degrees(hi):g} deg")


def fit(head: SensorHead, s: Spots, camera_path: str | Path | None = None) -> AlignmentFit:
    from scipy.optimize import least_squares

    check_pointings(head, s)

    def resid(x: FloatArray) -> FloatArray:
        h = replace(head, rangefinder_alignment_rad=(float(x[0]), float(x[1])))
        d = predicted(h, s, camera_path) - s.uv_px
        return np.where(np.isfinite(d), d, 1e4).ravel()  # behind the camera: far off, not NaN

    sol = least_squares(resid, np.asarray(head.rangefinder_alignment_rad, dtype=float), x_scale=1e-2)
    r = sol.fun.reshape(-1, 2)
    rms = float(np.sqrt(np.mean(np.sum(r * r, axis=1))))
    dof = max(sol.fun.size - 2, 1)
    s2 = float(np.sum(sol.fun**2)) / dof
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2
        sig = (float(math.sqrt(cov[0, 0])), float(math.sqrt(cov[1, 1])))
    except np.linalg.LinAlgError:
        raise InputError("the spots do not constrain the alignment (all at one pixel?)") from None
    return AlignmentFit(float(sol.x[0]), float(sol.x[1]), sig, rms, float(np.max(np.hypot(r[:, 0], r[:, 1]))),
                        int(s.range_m.size))


def patch_yaml(f: AlignmentFit, source: str, was: tuple[float, float]) -> str:
    return (f"# speer calibrate sensor-head: {f.n} rangefinder spots from {source}\n"
            f"# review, then copy into config/sensor_head.yaml (it was {list(was)}); 1 sigma "
            f"({math.degrees(f.sigma_rad[0]):.3f}, {math.degrees(f.sigma_rad[1]):.3f}) deg, pixel residual rms "
            f"{f.residual_rms_px:.2f}, max {f.residual_max_px:.2f}\n"
            f"rangefinder_alignment_rad: [{f.yaw_rad:.6f}, {f.pitch_rad:.6f}]\n")
