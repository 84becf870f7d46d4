"""The flight reconstructed from the bot's IMU and the launcher's measured exit speed (pure).

Strapdown in the plan's launch frame (origin at the tube exit, x toward the pit, z up), on the
IMU's own clock, from the tube exit the bot's flight core detected:
- Start: position the origin; velocity the measured exit speed along the plan's launch direction
  (cos theta, 0, sin theta) (the plan's speed where no valid measurement exists, with the spring's
  scatter as its sigma); attitude the plan's loading attitude, which the loader and the latch's
  phasing to the spin give the bot as it leaves the tube (speer_common/loading.py), as the bot's
  own attitude estimate takes it.
- Attitude: the bias-corrected gyro, each step the exact rotation of the mean of its two rates,
  composed on the right (body increments) by scipy's Rotation. Written apart from the bot's own
  estimator (speer_bot/flight/attitude.py) on purpose: the review checks the bot.
- Position: the specific force rotated into the launch frame plus gravity (0, 0, -g), integrated
  twice by the trapezoid rule (scipy.integrate.cumulative_trapezoid).
- Accelerometer offset: in vacuum the coast before ignition is free fall, so the true specific
  force there is only the spin's centripetal term at the IMU's offset from the centre, constant in
  the body frame while the rate is; the body-frame mean over the coast is removed (the chip's
  zero-g offset with it). In air drag is real specific force there: nothing is removed, and the
  LSM6DSOX's zero-g offset (+-20 mg typ., datasheet) is a stated sigma.
- Touchdown: the first of CONTACT_SAMPLES consecutive samples after the burn (or after the exit,
  unfired) whose specific force, offset removed, exceeds CONTACT_G of the body's gravity: the floor
  holds the bot up (at least 1 g at rest, far more in an impact) where the coast reads ~0 in vacuum
  and well under 0.1 g of drag at the speeds of a descent on Earth; a lone noise sample is not
  contact. The state just before it is the touchdown.
- 1 sigma of the touchdown position and speed: finite differences of the reconstruction in each
  independent input (exit speed; the loading attitude's 0.5 deg about each axis; the accelerometer
  offset per axis in air), root-sum-square.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import cumulative_trapezoid
from scipy.spatial.transform import Rotation

from speer_bot.flight.attitude import LOADING_SIGMA_RAD  # the loader's placement, as the bot's estimate takes it

FloatArray = NDArray[np.float64]

CONTACT_G = 0.5
CONTACT_SAMPLES = 3
ZERO_G_OFFSET_MPS2 = 0.020 * 9.80665  # LSM6DSOX zero-g level offset, typ. (datasheet)
SPRING_SCATTER_REL = 0.03  # the exit speed's sigma when the launcher measured none (spring efficiency spread)
COAST_MARGIN_S = 0.05  # the coast's mean starts this long after the exit and ends this long before the fire
MIN_COAST_SAMPLES = 50
MAX_GAP_S = 0.02  # a gap in the samples longer than this loses the attitude of a spinning bot


class ReconstructionError(ValueError):
    """The samples cannot support a reconstruction (the reason is the message)."""


@dataclass
class Start:
    exit_t_s: float  # the core's detected tube exit, IMU clock
    exit_speed_mps: float
    exit_speed_sigma_mps: float
    exit_speed_source: str
    launch_angle_rad: float
    loading_attitude_wxyz: tuple[float, float, float, float]
    gravity_mps2: float
    gyro_bias_radps: FloatArray
    vacuum: bool
    fire_t_s: float | None  # the core's fire sample, IMU clock (None: never fired)
    burn_time_s: float


@dataclass
class Flight:
    t_s: FloatArray  # from the exit
    position_m: FloatArray  # (N, 3) launch frame
    velocity_mps: FloatArray  # (N, 3)
    touchdown_index: int | None
    accel_offset_mps2: FloatArray  # removed (body frame)
    samples: tuple[FloatArray, FloatArray, FloatArray]  # the (t, a, g) integrated: the exit to the touchdown
    notes: list[str] = field(default_factory=list)


def _integrate(start: Start, t: FloatArray, a: FloatArray, g: FloatArray, q0: Rotation, v0: float,
               offset: FloatArray) -> tuple[FloatArray, FloatArray]:
    w = g - start.gyro_bias_radps
    w_mean = 0.5 * (w[:-1] + w[1:])
    steps = Rotation.from_rotvec(w_mean * np.diff(t)[:, None])
    # prefix products in log2(N) vectorised passes (Rotation has no cumulative product)
    p = steps
    shift = 1
    n = len(steps)
    while shift < n:
        p = Rotation.concatenate([p[:shift], p[:-shift] * p[shift:]])
        shift *= 2
    att = Rotation.concatenate([q0, q0 * p]) if n else q0
    acc = att.apply(a - offset) + np.array([0.0, 0.0, -start.gravity_mps2])
    th = start.launch_angle_rad
    vel = v0 * np.array([math.cos(th), 0.0, math.sin(th)]) + cumulative_trapezoid(acc, t, axis=0, initial=0.0)
    pos = cumulative_trapezoid(vel, t, axis=0, initial=0.0)
    return pos, vel


def _touchdown(start: Start, t: FloatArray, a: FloatArray, offset: FloatArray) -> int | None:
    after = start.exit_t_s + 0.1
    if start.fire_t_s is not None:
        after = start.fire_t_s + start.burn_time_s + 0.05
    hit = (t > after) & (np.linalg.norm(a - offset, axis=1) > CONTACT_G * start.gravity_mps2)
    run = np.convolve(hit.astype(int), np.ones(CONTACT_SAMPLES, dtype=int), mode="valid") == CONTACT_SAMPLES
    k = np.flatnonzero(run)
    return int(k[0]) if k.size else None


def reconstruct(start: Start, t: Any, a: Any, g: Any) -> Flight:
    """The flight from the exit to the touchdown (or the last sample). t, a, g: the IMU's samples
    (s, m/s^2 body, rad/s body), increasing t. Raises ReconstructionError."""
    t = np.asarray(t, dtype=float)
    a = np.asarray(a, dtype=float)
    g = np.asarray(g, dtype=float)
    if not math.isfinite(start.exit_t_s):
        raise ReconstructionError("the core detected no tube exit in the samples")
    if not (math.isfinite(start.exit_speed_mps) and start.exit_speed_mps > 0):
        raise ReconstructionError(f"no usable exit speed ({start.exit_speed_mps})")
    if t.ndim != 1 or a.shape != (t.size, 3) or g.shape != (t.size, 3):
        raise ReconstructionError(f"sample shapes t {t.shape}, a {a.shape}, g {g.shape}: need (N,), (N, 3), (N, 3)")
    k0 = int(np.searchsorted(t, start.exit_t_s))
    t, a, g = t[k0:], a[k0:], g[k0:]
    if t.size < MIN_COAST_SAMPLES:
        raise ReconstructionError(f"{t.size} samples after the exit: too few to reconstruct")
    if not (np.isfinite(a).all() and np.isfinite(g).all()):
        raise ReconstructionError("non-finite IMU samples after the exit")
    notes: list[str] = []
    offset = np.zeros(3)
    if start.vacuum:
        end = (start.fire_t_s if start.fire_t_s is not None else math.inf) - COAST_MARGIN_S
        coast = (t > start.exit_t_s + COAST_MARGIN_S) & (t < end)
        if start.fire_t_s is None:  # unfired: the coast is free fall until the floor holds the bot
            coast &= t < start.exit_t_s + 0.1
        if int(coast.sum()) >= MIN_COAST_SAMPLES:
            offset = a[coast].mean(axis=0)
            notes.append(f"accelerometer offset {np.linalg.norm(offset):.3f} m/s^2 from {int(coast.sum())} coast "
                         "samples removed (free fall in vacuum)")
        else:
            notes.append("coast too short to measure the accelerometer offset: none removed")
    else:
        notes.append("in air: drag is real specific force in the coast; the accelerometer offset is not removed "
                     f"(sigma {ZERO_G_OFFSET_MPS2:.2f} m/s^2 per axis)")
    td = _touchdown(start, t, a, offset)
    if td is not None:  # the state before contact is the touchdown
        t, a, g = t[:td], a[:td], g[:td]
        td -= 1
    if t.size < 2 or np.any(np.diff(t) > MAX_GAP_S):
        gap = float(np.max(np.diff(t))) if t.size > 1 else math.nan
        raise ReconstructionError(f"a {gap * 1e3:.0f} ms gap in the IMU samples between the exit and the touchdown")
    q0 = _quat(start.loading_attitude_wxyz)
    pos, vel = _integrate(start, t, a, g, q0, start.exit_speed_mps, offset)
    if td is None:
        notes.append("no touchdown impact in the samples: the reconstruction ends at the last sample")
    return Flight(t - start.exit_t_s, pos, vel, td, offset, (t, a, g), notes)


def _quat(wxyz: tuple[float, float, float, float]) -> Rotation:
    w, x, y, z = wxyz
    return Rotation.from_quat([x, y, z, w])


def touchdown_sigma(start: Start, flight: Flight) -> tuple[FloatArray, float]:
    """(1 sigma of the touchdown position per launch-frame axis (3,), of the touchdown speed) by
    finite differences in each independent input (module docstring), on the samples it flew."""
    if flight.touchdown_index is None:
        return np.full(3, math.nan), math.nan
    ts, a_s, g_s = flight.samples
    j = flight.touchdown_index
    p_ref, v_ref = flight.position_m[j], float(np.linalg.norm(flight.velocity_mps[j]))
    q0 = _quat(start.loading_attitude_wxyz)
    var_p, var_v = np.zeros(3), 0.0
    cases: list[tuple[Rotation, float, FloatArray]] = [
        (q0, start.exit_speed_mps + start.exit_speed_sigma_mps, flight.accel_offset_mps2)]
    for axis in np.eye(3):
        cases.append((q0 * Rotation.from_rotvec(LOADING_SIGMA_RAD * axis), start.exit_speed_mps,
                      flight.accel_offset_mps2))
    if not start.vacuum:
        cases += [(q0, start.exit_speed_mps, flight.accel_offset_mps2 + ZERO_G_OFFSET_MPS2 * axis)
                  for axis in np.eye(3)]
    for q, v0, off in cases:
        pos, vel = _integrate(start, ts, a_s, g_s, q, v0, off)
        var_p += (pos[j] - p_ref) ** 2
        var_v += (float(np.linalg.norm(vel[j])) - v_ref) ** 2
    return np.sqrt(var_p), math.sqrt(var_v)
