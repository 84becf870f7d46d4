"""When the bot ignites: its IMU-timed clock (stand-in for the speer_bot flight core).

DESIGN "The bot's flight": the bot has no link to the launcher's clock; it starts its own at the
launch it detects on its LSM6DSOX and ignites the planned time after that. This module models just
that timing, vectorised over Monte Carlo runs, until the bot flight core of a later issue (speer_bot)
replaces it; the launch-speed correction of the ignition time belongs to that issue and has a hook
here (`IgnitionCorrection`), zero by default.

Model, per run:
- The IMU samples at `odr_hz` on its own free-running clock: the first sample's phase relative to
  the latch opening is uniform over one sample period (drawn per run).
- Each sample is the true specific force in body axes (resting in the launcher: the reaction to
  gravity; in the tube: the spring's push along the tube plus the tube's support across it; after
  the tube: free fall, zero), then imu_model.ImuModel: per-run bias, white noise at the ODR,
  +/-16 g clipping (the ~21 g start of the pulse clips) and LSB quantization.
- Launch detected: the first sample with |f| above `launch_threshold_mps2` (default 50 m/s^2, ~5 g:
  far above rest, 1.6 m/s^2 plus bias, and below the pulse).
- Tube exit detected: after that, the first sample with |f| below `exit_threshold_mps2` (default
  10 m/s^2): the push falling to zero as the bot leaves. The plan's ignition_time_s counts from
  leaving the tube, and the end of the pulse is measured rather than a nominal ~25 ms stroke assumed,
  so a weak or strong stroke does not move the bot's time zero. The push falls at ~12 m/s^2 per ms
  at the end, so the exit threshold reads ~0.8 ms early; the sample period adds 0..1/ODR late.
- Ignition at detected exit + plan ignition_time_s + correction.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from speer_common.validation import FieldError
from speer_sim.dynamics.rigid_body import quat_conj, quat_exp, quat_mul, quat_rotate
from speer_sim.dynamics.spring_launch import LaunchResult
from speer_sim.sensors.imu_model import G0, ImuModel, ImuSpec, in_tube_specific_force
from speer_sim.world.noise import NoiseModel

FloatArray = NDArray[np.float64]
ODR_CODES_HZ = (12.5, 26.0, 52.0, 104.0, 208.0, 416.0, 833.0, 1660.0, 3330.0, 6660.0)  # CTRL1_XL


@dataclass(frozen=True)
class BotTimingParams:
    """The bot's launch detection (scenario `bot_timing:` section)."""

    odr_hz: float = 1660.0  # accelerometer output data rate, an LSM6DSOX ODR code
    launch_threshold_mps2: float = 50.0  # |specific force| above: launch started
    exit_threshold_mps2: float = 10.0  # then |specific force| below: left the tube (clock zero)

    def __post_init__(self) -> None:
        if self.odr_hz not in ODR_CODES_HZ:
            raise FieldError(
                "bot_timing.odr_hz", f"{self.odr_hz} is not an LSM6DSOX ODR ({', '.join(map(str, ODR_CODES_HZ))})"
            )
        fs = ImuSpec().accel_full_scale_g * G0
        if not 5.0 <= self.launch_threshold_mps2 < fs:
            raise FieldError(
                "bot_timing.launch_threshold_mps2", f"must be in [5, {fs:.0f}) m/s^2 (above rest, below full scale)"
            )
        if not 3.0 <= self.exit_threshold_mps2 <= self.launch_threshold_mps2:
            raise FieldError(
                "bot_timing.exit_threshold_mps2", "must be in [3 m/s^2, launch_threshold_mps2] (above rest)"
            )


@dataclass
class LaunchDetection:
    """Per run: the bot's time zero against the truth. NaN where no launch was detected."""

    launch_detected: NDArray[np.bool_]
    exit_error_s: FloatArray  # detected tube exit - true separation (> 0: the bot's clock is late)
    stroke_measured_s: FloatArray  # detected exit - detected launch (what the bot saw of the stroke)


# The launch-speed correction of the bot issue: detection -> seconds added to the plan's ignition.
IgnitionCorrection = Callable[[LaunchDetection], FloatArray]


def detect_launch(
    stroke: LaunchResult,
    launch_angle_rad: FloatArray,
    azimuth_rad: float,
    q_exit: FloatArray,
    w_b: FloatArray,
    gravity_mps2: float,
    params: BotTimingParams,
    noise: NoiseModel,
    sample_phase: FloatArray,
    accel_bias_mps2: FloatArray,
    rng: np.random.Generator,
) -> LaunchDetection:
    """Sample each run's stroke (record_pulse=True) as the bot's IMU does and find its time zero.

    q_exit, w_b: attitude at separation and body rate (N, 4), (N, 3); sample_phase in [0, 1) and
    accel_bias_mps2 (N, 3) drawn per run."""
    n = stroke.speed_mps.size
    if stroke.pulse_t_s.size < 2:
        raise ValueError("detect_launch needs the stroke's pulse (launch(..., record_pulse=True))")
    t_sep = stroke.stroke_time_s
    dt = 1.0 / params.odr_hz
    k = np.arange(-2, math.ceil(float(np.max(t_sep)) / dt) + 3)
    tau = (sample_phase[:, None] + k[None, :]) * dt  # (N, S) since the latch opened
    h = float(stroke.pulse_t_s[1] - stroke.pulse_t_s[0])
    kk = stroke.pulse_t_s.size
    x = np.clip(tau / h, 0.0, kk - 1.0)
    j = np.minimum(x.astype(np.intp), kk - 2)
    u = x - j
    pa = stroke.pulse_accel_mps2
    push = (1.0 - u) * np.take_along_axis(pa, j, axis=1) + u * np.take_along_axis(pa, j + 1, axis=1)
    th = np.asarray(launch_angle_rad, dtype=float)
    up = np.array([0.0, 0.0, gravity_mps2])
    in_tube = (tau >= 0.0) & (tau < t_sep[:, None])
    f_tube = in_tube_specific_force(push, th[:, None], azimuth_rad, gravity_mps2)  # (N, S, 3)
    f_in = np.where(in_tube[..., None], f_tube, 0.0)
    f_in = np.where((tau < 0.0)[..., None], up, f_in)
    q = quat_mul(q_exit[:, None, :], quat_exp(w_b[:, None, :] * (tau - t_sep[:, None])[..., None]))
    f_b = quat_rotate(quat_conj(q), f_in)
    imu = ImuModel(ImuSpec(odr_hz=params.odr_hz), noise, accel_bias_mps2[:, None, :], np.zeros((n, 1, 3)))
    a, _g, _ac, _gc = imu.measure(f_b, np.zeros_like(f_b), rng)
    mag = np.linalg.norm(a, axis=-1)
    above = mag > params.launch_threshold_mps2
    detected = above.any(axis=1)
    first = np.argmax(above, axis=1)
    after = (mag < params.exit_threshold_mps2) & (np.arange(k.size)[None, :] > first[:, None])
    exited = detected & after.any(axis=1)
    last = np.argmax(after, axis=1)
    rows = np.arange(n)
    t_launch = np.where(detected, tau[rows, first], np.nan)
    t_exit = np.where(exited, tau[rows, last], np.nan)
    return LaunchDetection(exited, t_exit - t_sep, t_exit - t_launch)


def ignition_after_exit_s(
    plan_ignition_s: FloatArray, detection: LaunchDetection, correction: IgnitionCorrection | None = None
) -> FloatArray:
    """True flight time (since separation) at which the bot ignites: its detected tube exit plus the
    plan's ignition time, plus the bot issue's correction (None: none). NaN: never ignites."""
    t = detection.exit_error_s + np.asarray(plan_ignition_s, dtype=float)
    if correction is not None:
        t = t + correction(detection)
    return np.where(detection.launch_detected, t, np.nan)
