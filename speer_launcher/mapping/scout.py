"""The floor map from a scout's descent: its downlinked frames, their sidecars and the flight's
trajectory, into a HeightMap merged with what the launcher had (pure: no rclpy).

Inputs, all untrusted (they came over the link or from a directory):
- frames `cam0_NNNNNN.jpg` with their sidecars `cam0_NNNNNN.json` (format 1, written by the bot:
  the IMU time and the time since separation at the capture's start, the bot's gyro-integrated
  attitude body -> launch frame of its launch with a 1-sigma, and the camera's mounting);
- the flight as the launcher knows it (`Flight`): launch angle, the measured exit speed and its
  sigma, the heading the launcher had at that launch relative to the map's frame, the plan's
  ignition time, gravity, and the tube exit's offset from the spring's axis (none: the origin).

Poses. Position: the coast is ballistic from the tube exit with the measured exit velocity along
the launch angle (ballistics.state_at), so a frame is used only before the planned ignition (in
the burn the bot leaves that parabola) and after separation; its 1-sigma grows with time from the
exit speed's sigma and the launch angle's. Attitude: the bot's estimate, with its sigma.
Frames of one flight are paired in time order (each with the next few whose baseline is long
enough); each pair goes through stereo.motion_stereo with the pair's error split into a common
part (pose A's sigmas: it moves the patch as a whole) and B's error relative to A (the growth of
the estimates between the captures); a refused pair says why and is skipped.
Points are kept only where they can be floor: inside the prior's rim ellipse, and within
gate_sigmas of the map's height there (a wall or the plateau in view is not the floor).
"""

from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from speer_common import frame_sidecar
from speer_common.link.files import RECEIVED_MANIFEST, whole_files
from speer_common.plan import InputError
from speer_launcher.flight_dynamics.ballistics import state_at
from speer_launcher.mapping.height_map import HeightMap
from speer_launcher.mapping.stereo import CameraPose, StereoConfig, motion_stereo
from speer_launcher.sensing.camera_model import Intrinsics, imx219
from speer_launcher.sensing.pit_prior import PitPrior

FloatArray = NDArray[np.float64]

SIDECAR_MAX_BYTES = frame_sidecar.MAX_BYTES
FRAME_MAX_BYTES = 4 << 20
MAX_FRAMES = 400  # per update: a flight at 1 Hz is tens of frames
MIN_REL_ATTITUDE_RAD = 1e-3  # between two captures: the gyro's scale error over a fraction of a turn
MIN_REL_POSITION_M = 0.01
NAME = re.compile(r"^cam0_(\d{6})\.json$")


class ScoutError(InputError):
    """A sidecar or a flight description that cannot be used: the file and the field named."""


@dataclass(frozen=True)
class Flight:
    launch_angle_rad: float
    exit_speed_mps: float
    exit_speed_sigma_mps: float
    heading_rad: float  # the launcher's turn at this launch since the map was registered
    ignition_time_s: float  # planned, from separation
    gravity_mps2: float
    launch_angle_sigma_rad: float = math.radians(0.2)  # the elevation servo's (the aim's tolerance)
    bot_id: int = 0  # 0: any bot's frames in the directory
    plan_id: int = 0  # 0: any plan's

    def __post_init__(self) -> None:
        for name in ("launch_angle_rad", "exit_speed_mps", "exit_speed_sigma_mps", "heading_rad", "ignition_time_s",
                     "gravity_mps2", "launch_angle_sigma_rad"):
            if not math.isfinite(float(getattr(self, name))):
                raise ScoutError(f"flight: {name} must be finite, got {getattr(self, name)}")
        if self.exit_speed_mps <= 0 or self.gravity_mps2 <= 0 or self.ignition_time_s <= 0:
            raise ScoutError("flight: exit speed, gravity and ignition time must be > 0")

    def position_m(self, t_s: float) -> tuple[FloatArray, float]:
        """(position in the map frame, its 1-sigma per axis) t_s after separation, on the coast."""
        x, z, _, _ = state_at(t_s, self.exit_speed_mps, self.launch_angle_rad, self.gravity_mps2)
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        p = np.array([c * x, s * x, z])
        return p, max(t_s * self.position_sigma_rate_mps, 0.02)

    @property
    def position_sigma_rate_mps(self) -> float:
        """The coast position's 1-sigma per second of flight: d(position) = t d(v0) along the launch
        direction and t v0 d(theta) across it."""
        return math.hypot(self.exit_speed_sigma_mps, self.exit_speed_mps * self.launch_angle_sigma_rad)

    def to_map(self, r_launch: FloatArray) -> FloatArray:
        """A rotation in the launch frame of this launch, in the map frame."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return np.asarray(rz @ r_launch)


@dataclass(frozen=True)
class ScoutFrame:
    image_path: Path
    bot_id: int
    plan_id: int | None
    t_since_separation_s: float | None
    attitude_wxyz: FloatArray | None
    attitude_sigma_rad: float | None
    boresight_body: FloatArray
    optical_x_body: FloatArray
    width: int
    height: int


def parse_sidecar(path: Path) -> ScoutFrame:
    """One sidecar (speer_common/frame_sidecar.py's format, checked there field by field) and the
    frame it names, which must carry its number; ScoutError names the file."""
    where = path.name
    try:
        with path.open("rb") as fh:
            raw = fh.read(SIDECAR_MAX_BYTES + 1)
    except OSError as exc:
        raise ScoutError(f"{where}: cannot read: {exc.strerror}") from None
    try:
        side = frame_sidecar.parse(raw)
    except frame_sidecar.SidecarError as exc:
        raise ScoutError(f"{where}: {exc}") from None
    m = NAME.match(where)
    if m is None or side.image != f"cam0_{m.group(1)}.jpg":
        raise ScoutError(f"{where}: image must be the frame of the same number, got {side.image!r}")
    q = np.asarray(side.attitude_wxyz, dtype=float) if side.attitude_wxyz is not None else None
    return ScoutFrame(path.with_name(side.image), side.bot_id, side.plan_id, side.t_since_separation_s, q,
                      side.attitude_sigma_rad, np.asarray(side.boresight_body, dtype=float),
                      np.asarray(side.optical_x_body, dtype=float), side.width, side.height)


def quat_matrix(q: FloatArray) -> FloatArray:
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    from scipy.spatial.transform import Rotation

    w, x, y, z = (float(v) for v in q / np.linalg.norm(q))
    return np.asarray(Rotation.from_quat([x, y, z, w]).as_matrix())


def camera_pose(frame: ScoutFrame, flight: Flight) -> CameraPose | None:
    """The frame's camera pose in the map frame, or None where the flight model does not hold (before
    separation, in or after the burn) or the bot had no attitude."""
    t = frame.t_since_separation_s
    if t is None or frame.attitude_wxyz is None or frame.attitude_sigma_rad is None:
        return None
    if not 0.0 < t < flight.ignition_time_s:
        return None
    p, sigma_p = flight.position_m(t)
    r_launch_body = quat_matrix(frame.attitude_wxyz)
    oz, ox = frame.boresight_body, frame.optical_x_body
    r_body_cam = np.stack([ox, np.cross(oz, ox), oz], axis=1)  # optical x, y = z x x, z
    return CameraPose(p, flight.to_map(r_launch_body @ r_body_cam), sigma_p, float(frame.attitude_sigma_rad))


@dataclass
class ScoutResult:
    scout: HeightMap | None  # the map the frames alone give (None: nothing usable)
    merged: HeightMap | None  # merged with the map given (None: nothing usable)
    frames: int = 0
    posed: int = 0
    pairs_tried: int = 0
    pairs_used: int = 0
    points: int = 0
    cells: int = 0
    refusals: Counter[str] = field(default_factory=Counter)
    rejected_files: list[str] = field(default_factory=list)
    still_arriving: int = 0  # frames (sidecar or image) the downlink has not listed whole yet

    def summary(self) -> str:
        why = ", ".join(f"{k} {v}" for k, v in self.refusals.most_common())
        bad = f"; {len(self.rejected_files)} sidecars refused" if self.rejected_files else ""
        if self.still_arriving:
            bad += f"; {self.still_arriving} frames still arriving (not in {RECEIVED_MANIFEST})"
        return (f"{self.frames} frames, {self.posed} with a pose on the coast, {self.pairs_used}/{self.pairs_tried} "
                f"pairs triangulated ({why or 'none refused'}), {self.points} floor points, {self.cells} cells{bad}")


def build(frames_dir: Path, flight: Flight, base: HeightMap, prior: PitPrior, *, resolution_m: float = 0.5,
          min_baseline_m: float = 2.0, pairs_per_frame: int = 2, gate_sigmas: float = 4.0,
          config: StereoConfig | None = None, intrinsics_config: str | Path | None = None) -> ScoutResult:
    """The scout map of one flight's frames and its merge onto `base` (the prior, or the map so far)."""
    import cv2

    res = ScoutResult(None, None)
    names = sorted(p for p in Path(frames_dir).glob("cam0_*.json") if NAME.match(p.name))[:MAX_FRAMES]
    # CFDP writes a file in place as it arrives: where the receiver keeps its list, only what it lists
    # whole is read (a directory put together by hand has no list, and is read as it is)
    whole = whole_files(Path(frames_dir)) if (Path(frames_dir) / RECEIVED_MANIFEST).is_file() else None
    usable: list[tuple[float, ScoutFrame, CameraPose]] = []
    for path in names:
        if whole is not None and path.name not in whole:
            res.still_arriving += 1
            continue
        try:
            f = parse_sidecar(path)
        except ScoutError as exc:
            res.rejected_files.append(str(exc))
            continue
        if whole is not None and f.image_path.name not in whole:
            res.still_arriving += 1
            continue
        if (flight.bot_id and f.bot_id != flight.bot_id) or (flight.plan_id and f.plan_id != flight.plan_id):
            continue
        res.frames += 1
        pose = camera_pose(f, flight)
        if pose is not None and f.t_since_separation_s is not None:
            usable.append((f.t_since_separation_s, f, pose))
    res.posed = len(usable)
    usable.sort(key=lambda u: u[0])
    pts_all: list[FloatArray] = []
    sig_all: list[FloatArray] = []
    cor_all: list[FloatArray] = []
    images: dict[Path, Any] = {}
    known = base.height_m[base.known()]
    base_median = float(np.median(known)) if known.size else None  # the floor where the map knows nothing

    def image(f: ScoutFrame) -> Any:
        if f.image_path not in images:
            ok = f.image_path.is_file() and f.image_path.stat().st_size <= FRAME_MAX_BYTES
            img = cv2.imread(str(f.image_path), cv2.IMREAD_GRAYSCALE) if ok else None
            images[f.image_path] = img if img is not None and img.shape == (f.height, f.width) else None
        return images[f.image_path]

    for i, (_, fa, pa) in enumerate(usable):
        partners = 0
        for _, fb, pb in usable[i + 1:]:
            if partners >= pairs_per_frame:
                break
            if float(np.linalg.norm(pb.position_m - pa.position_m)) < min_baseline_m:
                continue
            partners += 1
            res.pairs_tried += 1
            a, b = image(fa), image(fb)
            if a is None or b is None:
                res.refusals["frame missing or not its stated size"] += 1
                continue
            k: Intrinsics = imx219(fa.width, fa.height, intrinsics_config)
            hint = _floor_hint(base, pa, pb, base_median)
            # the pair's error: a common part (pose A's sigmas) moves the patch as a whole; B relative
            # to A is the estimator's growth between the two captures (the gyro's over that span, the
            # trajectory's over that span), far smaller than either pose's own
            ta, tb = fa.t_since_separation_s or 0.0, fb.t_since_separation_s or 0.0
            rel_att = math.sqrt(max(pb.attitude_sigma_rad**2 - pa.attitude_sigma_rad**2, MIN_REL_ATTITUDE_RAD**2))
            rel_pos = max(abs(tb - ta) * flight.position_sigma_rate_mps, MIN_REL_POSITION_M)
            try:
                sp = motion_stereo(a, b, pa, pb, k, floor_z_hint_m=hint, config=config,
                                   relative_position_sigma_m=rel_pos, relative_attitude_sigma_rad=rel_att)
            except InputError as exc:
                res.refusals[f"args: {exc}"] += 1
                continue
            if not sp.ok:
                res.refusals[sp.report.code] += 1
                continue
            keep = _floor_gate(sp.points_m, sp.sigma_z_m, base, prior, gate_sigmas, base_median)
            if not keep.any():
                res.refusals["no point on the floor"] += 1
                continue
            res.pairs_used += 1
            pts_all.append(sp.points_m[keep])
            sig_all.append(sp.sigma_z_pixel_m[keep])
            cor_all.append(sp.sigma_z_pose_m[keep])
    if not pts_all:
        return res
    pts, sig, cor = np.concatenate(pts_all), np.concatenate(sig_all), np.concatenate(cor_all)
    res.points = int(pts.shape[0])
    x0, y0 = float(np.floor(pts[:, 0].min())), float(np.floor(pts[:, 1].min()))
    nx = math.ceil((pts[:, 0].max() - x0) / resolution_m) + 2
    ny = math.ceil((pts[:, 1].max() - y0) / resolution_m) + 2
    scout = HeightMap.from_points(pts, sig, x0_m=x0, y0_m=y0, resolution_m=resolution_m, nx=nx, ny=ny,
                                  source="scout descent stereo", correlated_sigmas=cor)
    res.scout = scout
    res.cells = int(scout.known().sum())
    if res.cells:
        res.merged = _merge_onto(base, scout)
    return res


def _floor_hint(base: HeightMap, pa: CameraPose, pb: CameraPose, base_median: float | None) -> float | None:
    """The map's floor height under the pair (for the overlap test): its median where it knows none
    there, None where it knows none at all."""
    z, _ = base.sample(np.array([0.5 * (pa.position_m[0] + pb.position_m[0])]),
                       np.array([0.5 * (pa.position_m[1] + pb.position_m[1])]))
    return float(z[0]) if np.isfinite(z[0]) else base_median


def _floor_gate(points: FloatArray, sigma: FloatArray, base: HeightMap, prior: PitPrior, n_sigma: float,
                base_median: float | None) -> Any:
    """Points that can be floor: inside the rim, and within n_sigma of the map's height there (both
    sigmas); where the map knows nothing, within 5 m of its median floor."""
    inside = prior.normalised_radius(points[:, 0], points[:, 1]) < 1.0
    z, s = base.sample(points[:, 0], points[:, 1])
    median = base_median if base_median is not None else -prior.floor_depth_m
    near = np.where(np.isfinite(z), np.abs(points[:, 2] - z) <= n_sigma * np.hypot(s, sigma),
                    np.abs(points[:, 2] - median) <= 5.0)
    return inside & near


def _merge_onto(base: HeightMap, scout: HeightMap) -> HeightMap:
    """The scout's cells fused into the base map on the finer of the two grids: the base resampled
    where the scout did not reach."""
    if scout.resolution_m >= base.resolution_m:
        return base.merge(scout)
    # a grid at the scout's resolution over the base's extent, holding the base (bilinear)
    ny, nx = base.shape
    r = scout.resolution_m
    nxf = round((nx - 1) * base.resolution_m / r) + 1
    nyf = round((ny - 1) * base.resolution_m / r) + 1
    fine = HeightMap.empty(base.x0_m, base.y0_m, r, nxf, nyf, base.source)
    return fine.merge(base).merge(scout)
