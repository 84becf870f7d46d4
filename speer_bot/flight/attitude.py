"""The bot's attitude from its gyro: where its camera pointed when each frame was taken.

Pure (no rclpy, no wall time), on the IMU's own sample clock like the flight core.

Model
- Start: `reset(t_s, loading_attitude_wxyz)` when the core's gyro calibration completes
  (FlightCore.gyro_calibrations grows; its window ended at gyro_calibration_t): the bot was at rest
  in the loader then, in the attitude the plan carries (IgnitionPlan.loading_attitude, body ->
  launch frame of this launch). A reset without a loading attitude leaves no estimate (None),
  never identity.
- Propagation: `update(t, omega)` with the bias-corrected body rates (FlightCore.corrected_gyro) of
  every block the node feeds the core, sample by sample on the samples' own timestamps. Each step
  (t_{k-1}, t_k] is the exact rotation exp(omega_mean dt) of the mean of its two rates
  (trapezoid: second order in the rate's change; the first after a reset, its own sample's),
  composed on the right (body-frame increments):
  q(t_k) = q(t_{k-1}) * exp(omega_mean dt). The exponentials and products are written out in numpy
  (quat_exp, hamilton): the bot's install has no scipy (requirements/bot.txt: a Pi Zero 2 W's
  ~420 MB; test_package_split holds it to that), and test_attitude checks both against scipy's
  Rotation. The steps are composed by a prefix product in log2(N) vectorised passes, not a
  Python loop per sample. Blocks are queued and integrated together at a query or every
  flush_samples (the node's blocks are 1-20 samples, and per-call overheads would dominate).
- Samples at or before the reset, or not after the last one integrated, are skipped. A non-finite
  rate is replaced by the last finite one (counted in `held_samples`): the rate is smooth at the
  ODR, and one bad sample must not lose the attitude of a whole descent. A rate at the gyro's full
  scale (clipped: a hard landing's tumble) is not the rate: the estimate ends at the sample before
  it (`clipped_at_s`), until the next reset; frames before it keep theirs.
- 1-sigma per axis (rad), root-sum-square of independent terms, dt = time since reset, theta =
  angle turned since reset (integral of |omega| dt):
    loading:       loading_sigma_rad (the loader's placement: an ASSUMPTION, 0.5 deg);
    random walk:   N sqrt(dt), N the gyro rate noise density (rad/s/sqrt(Hz) = rad/sqrt(s));
    residual bias: (N / sqrt(T_cal)) dt, the calibration mean's own noise over its window T_cal;
    scale factor:  k theta, k the gyro sensitivity tolerance.
  Reported as the same figure on each axis (the scale-factor term is about the spin axis in truth:
  an isotropic bound is the honest one to give per axis without the covariance).

Figures (ErrorModel defaults): LSM6DSOX rate noise density 3.8 mdps/sqrt(Hz) (datasheet typ., the
figure the sim's IMU model uses, config/scenarios/*.yaml gyro_noise_density_mdps_rthz); sensitivity
tolerance 1 % (the brief's figure: the LSM6DSOX datasheet's own number was not found in the
reference text at hand, UNCONFIRMED); calibration window 0.25 s (CoreConfig.calibration_s).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

LSM6DSOX_RATE_NOISE_DENSITY_RADPS_RTHZ = math.radians(3.8e-3)  # 3.8 mdps/sqrt(Hz), datasheet typ.
GYRO_SENSITIVITY_TOLERANCE = 0.01  # 1 %: UNCONFIRMED for the LSM6DSOX (module docstring)
LOADING_SIGMA_RAD = math.radians(0.5)  # the loader's placement, 1 sigma per axis: an assumption


class AttitudeError(ValueError):
    """Input the estimator refuses (bad shapes, a loading attitude that is not a unit quaternion)."""


@dataclass(frozen=True)
class ErrorModel:
    """The error sources of the estimate (module docstring), 1 sigma."""

    noise_density_radps_rthz: float = LSM6DSOX_RATE_NOISE_DENSITY_RADPS_RTHZ
    sensitivity_tolerance: float = GYRO_SENSITIVITY_TOLERANCE
    loading_sigma_rad: float = LOADING_SIGMA_RAD
    calibration_s: float = 0.25
    gyro_full_scale_radps: float = math.radians(2000.0)  # CoreConfig's FS; at 99 % of it a rate is clipped

    def terms(self, dt_s: float | FloatArray, turned_rad: float | FloatArray) -> dict[str, FloatArray]:
        """Each term's 1-sigma per axis (rad) after dt_s since reset and turned_rad turned."""
        dt = np.maximum(np.asarray(dt_s, dtype=float), 0.0)
        n = self.noise_density_radps_rthz
        return {
            "loading": np.full(dt.shape, self.loading_sigma_rad),
            "random_walk": n * np.sqrt(dt),
            "residual_bias": n / math.sqrt(self.calibration_s) * dt,
            "scale_factor": self.sensitivity_tolerance * np.abs(np.asarray(turned_rad, dtype=float)),
        }

    def sigma_rad(self, dt_s: float | FloatArray, turned_rad: float | FloatArray) -> FloatArray:
        return np.sqrt(sum(v * v for v in self.terms(dt_s, turned_rad).values()))


@dataclass(frozen=True)
class AttitudeEstimate:
    """The attitude at one IMU sample time."""

    t_s: float
    q_wxyz: tuple[float, float, float, float]  # body -> launch frame of this launch
    sigma_rad: float  # 1 sigma per axis
    turned_rad: float  # angle turned since the reset


def hamilton(a: FloatArray, b: FloatArray) -> FloatArray:
    """a * b (Hamilton) of scalar-last quaternions stored by component, (4, ...) (x, y, z, w rows:
    scipy's order, transposed so each row is contiguous), broadcast."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def quat_exp(rotvec: FloatArray) -> FloatArray:
    """exp of rotation vectors (N, 3) as quaternions (4, N) by component (x, y, z, w): the exact
    rotation by |v| about v/|v|; sin(x/2)/x by its series below 1e-4 rad (no 0/0)."""
    th = np.sqrt(np.einsum("ij,ij->i", rotvec, rotvec))
    half = 0.5 * th
    small = th < 1e-4
    k = np.where(small, 0.5 - th * th / 48.0, np.sin(half) / np.where(small, 1.0, th))
    return np.vstack([(rotvec * k[:, None]).T, np.cos(half)[None, :]])


def _prefix_products(steps: FloatArray) -> FloatArray:
    """P[:, k] = steps[:, 0] * ... * steps[:, k] for (4, N) (an inclusive Hillis-Steele scan:
    log2(N) vectorised passes)."""
    p = steps
    shift = 1
    while shift < p.shape[1]:
        p = np.concatenate([p[:, :shift], hamilton(p[:, :-shift], p[:, shift:])], axis=1)
        shift *= 2
    return p


class AttitudeEstimator:
    """Gyro-propagated attitude from the loading attitude (module docstring)."""

    def __init__(self, model: ErrorModel | None = None, history_s: float = 2.0, flush_samples: int = 2048) -> None:
        """history_s: how far back `attitude_at` answers (a camera capture starts within a poll).
        flush_samples: blocks are queued and integrated together when a query comes or this many
        wait (a node's blocks are 1-20 samples: per-call overheads would dominate)."""
        self.model = model if model is not None else ErrorModel()
        self.history_s = float(history_s)
        self.flush_samples = int(flush_samples)
        self.reset_t = math.nan
        self.last_t = math.nan  # the last sample accepted (queued or integrated)
        self.counters = {"resets": 0, "resets_without_attitude": 0, "samples": 0, "held_samples": 0,
                         "clipped_blocks": 0}
        self._q = np.zeros(4)  # xyzw at _int_t (valid only when _valid)
        self._valid = False
        self._extra_sigma = 0.0  # an anchor's own error (the latch's phase at the tube exit)
        self.clipped_at_s = math.nan  # the first clipped sample since the reset: no estimate from it on
        self._int_t = math.nan
        self._turned = 0.0
        self._w_prev = np.zeros(3)
        self._pending: list[tuple[FloatArray, FloatArray]] = []
        self._n_pending = 0
        # blocks of (t (N,), quaternions xyzw (N, 4), turned (N,)), oldest first
        self._hist: deque[tuple[FloatArray, FloatArray, FloatArray]] = deque()

    @property
    def valid(self) -> bool:
        """True when there is an estimate (a reset with a loading attitude)."""
        return self._valid

    def reset(self, t_s: float, loading_attitude_wxyz: tuple[float, float, float, float] | None) -> None:
        """The bot at rest at t_s in loading_attitude_wxyz (None: not given, no estimate until the
        next reset that has one). Raises AttitudeError (and leaves no estimate) for a bad one."""
        self._hist.clear()
        self._pending, self._n_pending = [], 0
        self.counters["resets"] += 1
        self.reset_t = self.last_t = self._int_t = float(t_s)
        self._extra_sigma = 0.0
        self.clipped_at_s = math.nan
        self._turned = 0.0
        self._w_prev = np.full(3, np.nan)  # the first step takes its own sample's rate
        self._valid = False
        if loading_attitude_wxyz is None:
            self.counters["resets_without_attitude"] += 1
            return
        q = np.asarray(loading_attitude_wxyz, dtype=float)
        if q.shape != (4,) or not np.isfinite(q).all() or abs(float(np.linalg.norm(q)) - 1.0) > 1e-6:
            raise AttitudeError(f"loading attitude must be a finite unit quaternion (w, x, y, z), got {q.tolist()}")
        self._q = np.array([q[1], q[2], q[3], q[0]]) / float(np.linalg.norm(q))
        self._valid = True
        self._hist.append((np.array([self.reset_t]), self._q[None, :].copy(), np.zeros(1)))

    def anchor_at_exit(self, release_t_s: float, exit_t_s: float, loading_attitude_wxyz: tuple[float, ...] | None,
                       omega_radps: FloatArray, phase_sigma_rad: float) -> None:
        """The bot left the tube in a known attitude: the plan's loading attitude at release_t_s
        (the loader's and the latch's contract: the latch is phased to the spin), turned at the
        body rate omega until exit_t_s (equal times: the attitude at the exit itself). Start again
        from there with the latch's phase error added (its timing sigma times the spin rate); the
        samples after exit_t_s continue it."""
        if loading_attitude_wxyz is None:
            return
        w = np.asarray(omega_radps, dtype=float)
        if w.shape != (3,) or not np.isfinite(w).all() or not exit_t_s >= release_t_s:
            return
        q = np.asarray(loading_attitude_wxyz, dtype=float)
        q_xyzw = np.array([q[1], q[2], q[3], q[0]])
        step = quat_exp((w * (exit_t_s - release_t_s))[None, :])
        q_exit = hamilton(q_xyzw[:, None], step)[:, 0]
        x, y, z, qw = (float(c) for c in q_exit / np.linalg.norm(q_exit))
        self.reset(exit_t_s, (qw, x, y, z))
        self._extra_sigma = float(phase_sigma_rad)
        self._w_prev = w.copy()
        self.counters["exit_anchors"] = self.counters.get("exit_anchors", 0) + 1

    def update(self, t: FloatArray, omega_radps: FloatArray) -> None:
        """Take a block: t (N,) increasing sample times (s), omega (N, 3) bias-corrected body rates
        (rad/s). Samples not after the last one taken are skipped. Integrated lazily (__init__)."""
        t = np.asarray(t, dtype=float)
        w = np.asarray(omega_radps, dtype=float)
        if t.ndim != 1 or w.shape != (t.size, 3):
            raise AttitudeError(f"block shapes t {t.shape}, omega {w.shape}: need (N,), (N, 3)")
        if not self._valid or t.size == 0 or math.isfinite(self.clipped_at_s):
            return
        if not t[0] > self.last_t:  # scalar test first: the usual block is all new
            keep = t > self.last_t
            t, w = t[keep], w[keep]
            if t.size == 0:
                return
        clip = 0.99 * self.model.gyro_full_scale_radps
        if float(np.nanmax(np.abs(w), initial=0.0)) >= clip:
            k = int(np.argmax((np.abs(w) >= clip).any(axis=1)))
            self.clipped_at_s = float(t[k])
            self.counters["clipped_blocks"] += 1
            t, w = t[:k], w[:k]
            if t.size == 0:
                return
        self._pending.append((t, w))
        self._n_pending += t.size
        self.last_t = float(t[-1])
        if self._n_pending >= self.flush_samples:
            self._flush()

    def _flush(self) -> None:
        if not self._pending:
            return
        t = np.concatenate([p[0] for p in self._pending])
        w = np.concatenate([p[1] for p in self._pending])
        self._pending, self._n_pending = [], 0
        if not np.isfinite(w).all():  # hold the last finite rate (module docstring)
            bad = ~np.isfinite(w).all(axis=1)
            self.counters["held_samples"] += int(bad.sum())
            idx = np.maximum.accumulate(np.where(bad, -1, np.arange(t.size)))
            held = self._w_prev if np.isfinite(self._w_prev).all() else np.zeros(3)  # at rest after a reset
            w = np.vstack([held[None, :], w])[idx + 1]
        if not np.isfinite(self._w_prev).all():
            self._w_prev = w[0].copy()
        dt = np.diff(t, prepend=self._int_t)
        if not float(dt.min()) > 0.0:  # the core refuses such blocks first; never integrate backwards
            raise AttitudeError("sample times must be increasing")
        w_mean = 0.5 * (np.vstack([self._w_prev[None, :], w[:-1]]) + w)
        rv = w_mean * dt[:, None]
        steps = quat_exp(rv)  # the exact rotation of each step
        q4 = hamilton(self._q[:, None], _prefix_products(steps))
        q = (q4 / np.sqrt(np.einsum("ij,ij->j", q4, q4))).T
        turned = self._turned + np.cumsum(np.linalg.norm(rv, axis=1))
        self._q = q[-1].copy()
        self._turned = float(turned[-1])
        self._w_prev = w[-1].copy()
        self._int_t = float(t[-1])
        self.counters["samples"] += int(t.size)
        self._hist.append((t, q, turned))
        while len(self._hist) > 1 and self._hist[1][0][0] <= self._int_t - self.history_s:
            self._hist.popleft()

    def latest(self) -> AttitudeEstimate | None:
        """The attitude at the last sample taken (None: no estimate, or lost to a clipped rate)."""
        return None if math.isfinite(self.clipped_at_s) else self.attitude_at(self.last_t)

    def attitude_at(self, t_s: float) -> AttitudeEstimate | None:
        """The attitude at the latest sample at or before t_s, if that is a sample this estimator
        has taken and still holds (history_s), and t_s is no later than the last one; else None."""
        if not self._valid or not math.isfinite(t_s) or t_s > self.last_t or t_s >= self.clipped_at_s:
            return None
        self._flush()
        if t_s < self._int_t - self.history_s:  # blocks are kept whole: the age bound is per query
            return None
        for bt, bq, bturn in reversed(self._hist):
            if bt[0] <= t_s:
                k = int(np.searchsorted(bt, t_s, side="right")) - 1
                x, y, z, w = (float(c) for c in bq[k])
                if w < 0.0:  # one sign for the same rotation: w >= 0
                    w, x, y, z = -w, -x, -y, -z
                ts, turned = float(bt[k]), float(bturn[k])
                sigma = math.hypot(float(self.model.sigma_rad(ts - self.reset_t, turned)), self._extra_sigma)
                return AttitudeEstimate(ts, (w, x, y, z), sigma, turned)
        return None
