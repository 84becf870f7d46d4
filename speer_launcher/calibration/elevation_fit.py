"""The elevation servo's true angles from the bot's accelerometer at rest in the tube (pure).

Why the bot: it is the one inclinometer the launcher always carries. Loaded for a launch at the
commanded elevation theta_c in the plan's loading attitude q_L (body -> launch frame), the bot sits
still through the gyro calibration; its accelerometer reads the specific force
    f_b = R(turn(d) q_L)^T (0, 0, g) + b,
with d the tube's true elevation minus the commanded (turn(d) raises launch-frame directions by d,
as the tube does) and b the accelerometer's zero-g offset (the LSM6DSOX's 20 mg typ.: 1.15 deg on
Earth taken alone, 7 deg on the Moon). One launch cannot tell d from b's part along the tube; several
launches at different elevations and loading attitudes can: d_i for every launch and b are fitted
together by least squares (scipy), each launch's mean weighted by its standard error, the 1-sigma
from the fit's covariance scaled by its residual. The angle table is then servo_fit's, from the
pulse each launch commanded and the angle it got. Accelerometer scale and cross-axis errors are
not modelled (0.1 % scale on |g| is 0.06 deg at 45 deg): the residual says when they matter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from speer_common.plan import InputError

FloatArray = NDArray[np.float64]
MIN_LAUNCHES = 2  # the offset and the angles apart; the table itself needs servo_fit.MIN_POINTS pulses
MIN_SAMPLES = 10  # accelerometer samples in a rest window
REST_GYRO_RADPS = 0.02  # above this the bot is not at rest (the wheels are held, nothing turns it)
GRAVITY_TOLERANCE_REL = 0.05  # |f| further from the gravity given than this share plus the offset's 3 sigma:
ACCEL_OFFSET_SIGMA_MPS2 = 0.020 * 9.80665  # per axis (LSM6DSOX zero-g offset, 20 mg typ.)  the wrong body
SEM_FLOOR_MPS2 = 1e-3  # a mean is not trusted below this (quantisation, temperature drift over a session)
REST_SPAN_S = 0.9  # the window: this long, ending REST_GUARD_S before the spin-up's first setpoint
REST_GUARD_S = 0.05


@dataclass(frozen=True)
class RestWindow:
    """One launch's bot at rest in the tube."""

    source: str
    pulse_s: float  # the elevation servo pulse the aim node commanded
    commanded_rad: float  # the elevation it was commanded to
    loading_wxyz: tuple[float, float, float, float]  # the plan's loading attitude, body -> launch frame
    accel_mps2: tuple[float, float, float]  # mean specific force, body frame
    accel_sem_mps2: float  # standard error of that mean per axis (the largest)
    samples: int
    gravity_mps2: float  # the plan's


@dataclass(frozen=True)
class ElevationFit:
    angle_rad: FloatArray  # each launch's true elevation
    offset_rad: FloatArray  # true - commanded
    sigma_rad: FloatArray  # 1 sigma of each angle
    accel_offset_mps2: FloatArray  # b, body frame
    accel_offset_sigma_mps2: FloatArray
    residual_rms_mps2: float
    launches: int


def _turn(d: float) -> Rotation:
    return Rotation.from_rotvec([0.0, -d, 0.0])


def _model(x: FloatArray, q_load: list[Rotation], g: float) -> FloatArray:
    n = len(q_load)
    b = x[n:]
    up = np.array([0.0, 0.0, g])
    return np.concatenate([(_turn(float(x[i])) * q_load[i]).inv().apply(up) + b for i in range(n)])


def fit(windows: list[RestWindow], gravity_mps2: float) -> ElevationFit:
    """Every launch's true elevation and the accelerometer offset; InputError when the windows
    cannot support it (too few, the wrong gravity, an offset the launches cannot separate)."""
    if not (math.isfinite(gravity_mps2) and gravity_mps2 > 0):
        raise InputError(f"gravity {gravity_mps2!r} m/s^2 must be a positive number")
    if len(windows) < MIN_LAUNCHES:
        raise InputError(f"{len(windows)} launch(es) at rest; the accelerometer's offset and the angles need at "
                         f"least {MIN_LAUNCHES} launches at different elevations")
    for w in windows:
        norm = float(np.linalg.norm(w.accel_mps2))
        if abs(norm - gravity_mps2) > GRAVITY_TOLERANCE_REL * gravity_mps2 + 3.0 * math.sqrt(3.0) * \
                ACCEL_OFFSET_SIGMA_MPS2:
            raise InputError(f"{w.source}: the bot at rest reads {norm:.3f} m/s^2, not the {gravity_mps2:g} m/s^2 "
                             "given (--gravity: the body the launches were made on)")
    if np.ptp([w.commanded_rad for w in windows]) < math.radians(5.0):
        raise InputError("the launches' commanded elevations span less than 5 deg: the accelerometer's offset "
                         "along the tube cannot be told from the servo's error (spread the elevations)")
    q_load = [Rotation.from_quat([w.loading_wxyz[1], w.loading_wxyz[2], w.loading_wxyz[3], w.loading_wxyz[0]])
              for w in windows]
    meas = np.concatenate([np.asarray(w.accel_mps2, dtype=float) for w in windows])
    weight = 1.0 / np.repeat([max(w.accel_sem_mps2, SEM_FLOOR_MPS2) for w in windows], 3)
    n = len(windows)
    res = least_squares(lambda x: (_model(x, q_load, gravity_mps2) - meas) * weight, np.zeros(n + 3),
                        x_scale=np.concatenate([np.full(n, 0.01), np.full(3, 0.1)]), method="lm")
    jac = res.jac
    dof = max(meas.size - (n + 3), 1)
    chi2 = float(np.sum(res.fun ** 2)) / dof
    if np.linalg.matrix_rank(jac) < n + 3:
        raise InputError("the launches cannot separate the accelerometer's offset from the servo's error (the fit is "
                         "degenerate): vary the elevation and the loading")
    cov = np.linalg.inv(jac.T @ jac) * max(chi2, 1.0)
    sig = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    resid = _model(res.x, q_load, gravity_mps2) - meas
    d = res.x[:n]
    if not np.all(np.isfinite(sig)) or np.any(sig[:n] > math.radians(2.0)):
        raise InputError("the launches cannot separate the accelerometer's offset from the servo's error (an angle's "
                         f"1 sigma {math.degrees(float(np.max(sig[:n]))):.2f} deg): vary the elevation and the loading")
    commanded = np.array([w.commanded_rad for w in windows])
    return ElevationFit(commanded + d, d, sig[:n], res.x[n:], sig[n:], float(np.sqrt(np.mean(resid ** 2))), n)


def rest_window_from_recording(path: str | Path) -> RestWindow:
    """The bot at rest in the tube in one mission recording: the last REST_SPAN_S before the spin
    node's first setpoint (the gyro calibration's window), with the aim node's commanded pulse and
    elevation there and the plan's loading attitude (as the sequencer gave it)."""
    from speer_common.loading import plan_loading_attitude
    from speer_launcher import recording
    from speer_launcher.mission.convert import solution_from_msg

    topics = {"/launcher/aim_state", "/bot/imu_raw", "/launcher/wheel_state", "/launcher/solution"}
    rec = recording.read(path, topics)
    missing = [t for t in sorted(topics) if not rec.get(t)]
    if missing:
        raise InputError(f"{path}: no {', '.join(missing)} in the recording: no launch at rest to measure")
    spun = [t for t, m in rec.get("/launcher/wheel_state") if max(abs(v) for v in m.target_radps) > 0.0]
    if not spun:
        raise InputError(f"{path}: the wheels were never commanded: no gyro calibration window before a spin-up")
    t1 = spun[0] - REST_GUARD_S
    t0 = t1 - REST_SPAN_S
    aim = [m for t, m in rec.get("/launcher/aim_state") if t0 <= t <= t1]
    if not aim or not all(m.at_target for m in aim):
        raise InputError(f"{path}: the elevation servo was not settled through the rest window ({t0:.2f}..{t1:.2f} s)")
    pulses = {round(float(m.elevation_servo_pulse_s), 9) for m in aim}
    targets = {round(float(m.target_elevation_rad), 9) for m in aim}
    if len(pulses) != 1 or len(targets) != 1 or not min(pulses) > 0.0:
        raise InputError(f"{path}: the commanded elevation pulse changed or was not recorded in the rest window "
                         f"({sorted(pulses)} s)")
    (pulse_s,), (target_rad,) = pulses, targets
    raw = [m for t, m in rec.get("/bot/imu_raw") if t0 <= t <= t1]
    if len(raw) < MIN_SAMPLES:
        raise InputError(f"{path}: {len(raw)} accelerometer samples at rest; at least {MIN_SAMPLES} are needed")
    acc = np.array([[m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z] for m in raw])
    gyr = np.array([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z] for m in raw])
    if not (np.all(np.isfinite(acc)) and np.all(np.isfinite(gyr))):
        raise InputError(f"{path}: non-finite IMU samples in the rest window")
    peak = float(np.max(np.linalg.norm(gyr - np.median(gyr, axis=0), axis=1)))
    if peak > REST_GYRO_RADPS:
        raise InputError(f"{path}: the bot turned at {peak:.3f} rad/s in the rest window (> {REST_GYRO_RADPS} "
                         "rad/s): not at rest")
    sol = rec.last("/launcher/solution")
    w, x, y, z = (float(c) for c in plan_loading_attitude(solution_from_msg(sol)))
    if abs(float(sol.launch_angle_rad) - target_rad) > 1e-6:
        raise InputError(f"{path}: the servo was commanded {math.degrees(target_rad):.3f} deg, the plan "
                         f"says {math.degrees(float(sol.launch_angle_rad)):.3f} deg: not the launch the plan loaded")
    sem = float(np.max(np.std(acc, axis=0, ddof=1))) / math.sqrt(acc.shape[0])
    return RestWindow(str(path), pulse_s, target_rad, (w, x, y, z),
                      tuple(float(v) for v in acc.mean(axis=0)), sem, int(acc.shape[0]),  # type: ignore[arg-type]
                      float(sol.gravity_mps2))
