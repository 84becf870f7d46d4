"""The simulated world's ground truth during a mission (pure core behind sim_world_node).

Takes actuator events (elevation, preload, wheel speeds, loading attitude, release, ignition) and
answers truth queries at any sim time: the bot's state, its true IMU signals, the rangefinder's ray.

Frames (spin_transfer.py): commands come in the launch frame (the loading attitude is the plan's,
x along the launcher's azimuth); truth is answered in the terrain frame (the scenario's: terrain,
target and ray casts), which is the launch frame rotated by Rz(azimuth). BotTruth p, v, q are
terrain-frame (q: body -> terrain), w_b body axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from speer_sim.dynamics.flight import FlightConfig, FlightResult, fly
from speer_sim.dynamics.rigid_body import BodyState, quat_conj, quat_exp, quat_mul, quat_rotate
from speer_sim.dynamics.spin_transfer import body_rates, launch_to_terrain
from speer_sim.dynamics.spring_launch import launch
from speer_sim.sensors.imu_model import ImuTruth
from speer_sim.sensors.raycast import boresight, cast_one
from speer_sim.world import scenario
from speer_sim.world.truth import Truth

FloatArray = NDArray[np.float64]


# a wheel command above the servo's limit saturates up to this factor and is refused beyond it
WHEEL_SATURATION_FACTOR = 2.0


class ActuatorEventError(ValueError):
    """An actuator event the world refuses (non-finite or out-of-range value); nothing changes."""


def _finite(event: str, values: FloatArray | tuple[float, ...]) -> None:
    if not np.all(np.isfinite(np.asarray(values, dtype=float))):
        raise ActuatorEventError(f"{event}: non-finite value in {list(values)}")


@dataclass
class LaunchRecord:
    """Truth of one launch (sim_world's latched sim/launch_truth). Times are sim time; vectors in
    the launch frame unless named terrain."""

    launch_count: int
    release_s: float
    separation_s: float
    compression_m: float
    launch_angle_rad: float
    exit_velocity_launch_mps: FloatArray  # (3,)
    body_rate_radps: FloatArray  # (3,) body axes
    exit_attitude_launch: FloatArray  # (4,) body -> launch frame, scalar first
    spring_efficiency: float
    ignition_s: float | None = None  # sim time the motor ignited
    touchdown_s: float | None = None  # sim time of first terrain contact
    touchdown_p: FloatArray | None = None  # (3,) terrain frame
    touchdown_v: FloatArray | None = None  # (3,) terrain frame


@dataclass
class BotTruth:
    t_s: float
    phase: str  # loaded | flying | landed
    p: FloatArray
    v: FloatArray
    q: FloatArray  # scalar first, body -> terrain frame
    w_b: FloatArray


class SimWorld:
    def __init__(self, sc: scenario.Scenario, seed: int = 0, truth: Truth | None = None, noise: bool = True) -> None:
        """truth: the real bot and launcher (default the scenario's, truth.py). noise: draw the
        scenario's spring-efficiency and wheel-slip noise at each release (False: the truth's exact
        efficiency and no slip, nothing drawn -- the noise-free world of Monte Carlo's Draws.none)."""
        self.sc = sc
        self.noise = bool(noise)
        self.truth = truth if truth is not None else sc.truth
        self.lp = self.truth.launcher
        self.rng = np.random.default_rng(seed)
        self.saturated_wheel_commands = 0
        self.launch_count = 0
        self.reset()

    def reset(self) -> None:
        """A new bot in the launcher: its stroke's efficiency and its wheel slips are drawn now
        (noise on), so the gyro shows the slipping spin while it is still in the wheels."""
        nz = self.sc.noise
        self._eta = self.lp.spring_efficiency
        if self.noise:
            self._eta *= 1.0 + self.rng.normal(0.0, nz.spring_efficiency_rel)
        self._slips = self.rng.normal(0.0, nz.wheel_slip_rel, 2) if self.noise else np.zeros(2)
        self.record: LaunchRecord | None = None
        self.elevation_rad = math.radians(45.0)
        self.compression_m = 0.0
        self.wheels = (0.0, 0.0)
        self.q_load = np.array([1.0, 0.0, 0.0, 0.0])  # the loader's attitude, launch frame
        self.release_t: float | None = None
        self.ignite_t: float | None = None
        self._flight: FlightResult | None = None
        self._run: dict[str, FloatArray] | None = None  # the recorded flight, unpacked once per flight
        self._state0: BodyState | None = None
        self._imu: ImuTruth | None = None

    # --- actuator events ---------------------------------------------------------------------
    # Each raises ActuatorEventError (a ValueError) on a non-finite or impossible value and then
    # leaves the world unchanged.
    def set_elevation(self, rad: float) -> None:
        """Elevation servo target; outside the launcher's angle range it is refused."""
        _finite("elevation", (rad,))
        lo, hi = self.lp.min_launch_angle_rad, self.lp.max_launch_angle_rad
        if not lo <= rad <= hi:
            raise ActuatorEventError(f"elevation {rad} rad outside the launcher's range [{lo}, {hi}]")
        self.elevation_rad = float(rad)

    def set_preload(self, m: float) -> None:
        _finite("preload", (m,))
        if not 0.0 <= m <= self.lp.max_compression_m:
            raise ActuatorEventError(f"preload {m} m outside [0, {self.lp.max_compression_m}]")
        self.compression_m = float(m)

    def set_wheels(self, w0: float, w1: float) -> bool:
        """Wheel servo speeds (rad/s). The servos saturate at the truth's wheel_max_speed_radps: a
        command up to WHEEL_SATURATION_FACTOR times that is clipped to it (returns True, counted in
        saturated_wheel_commands); beyond, it is nonsense, not a servo limit, and is refused."""
        _finite("wheels", (w0, w1))
        w_max = self.lp.wheel_max_speed_radps
        if max(abs(w0), abs(w1)) > WHEEL_SATURATION_FACTOR * w_max:
            raise ActuatorEventError(
                f"wheels ({w0}, {w1}) rad/s beyond {WHEEL_SATURATION_FACTOR:g} x the servo limit {w_max} rad/s"
            )
        clipped = (float(np.clip(w0, -w_max, w_max)), float(np.clip(w1, -w_max, w_max)))
        saturated = clipped != (float(w0), float(w1))
        self.saturated_wheel_commands += int(saturated)
        self.wheels = clipped
        return saturated

    def load_attitude(self, q_wxyz: FloatArray) -> None:
        q = np.asarray(q_wxyz, dtype=float)
        _finite("attitude", q)
        norm = float(np.linalg.norm(q))
        if norm < 1e-9:
            raise ActuatorEventError("attitude: zero quaternion")
        self.q_load = q / norm

    def release(self, t_now: float) -> None:
        """Latch opens at t_now: the stroke runs (noisy efficiency unless noise is off), the bot
        leaves the tube."""
        if self.release_t is not None:
            return
        eta = self._eta
        st = launch(
            self.truth.spring(),
            np.array([self.compression_m]),
            np.array([eta]),
            self.elevation_rad,
            self.truth.bot.mass_kg,
            self.sc.gravity_mps2,
            record_pulse=True,
        )
        w_b = self._wheel_body_rate()[None, :]
        th, az = self.elevation_rad, self.sc.launcher_pose.azimuth_rad
        v0 = float(st.speed_mps[0])
        self.stroke_s = float(st.stroke_time_s[0])
        self.release_t = t_now + self.stroke_s  # separation instant (flight t = 0)
        # the loading attitude is the attitude at tube exit (spin_transfer.py), as in Monte Carlo
        q0 = self._q_load_terrain()[None, :]
        v = v0 * np.array([[math.cos(th) * math.cos(az), math.cos(th) * math.sin(az), math.sin(th)]])
        self._state0 = BodyState(np.zeros((1, 3)), v, q0, w_b, np.full(1, self.truth.bot.mass_kg))
        self._pulse = (st.pulse_t_s, st.pulse_accel_mps2[0])
        self.launch_count += 1
        v_launch = v0 * np.array([math.cos(th), 0.0, math.sin(th)])
        self.record = LaunchRecord(
            self.launch_count,
            t_now,
            self.release_t,
            self.compression_m,
            th,
            v_launch,
            w_b[0].copy(),
            self.q_load.copy(),
            float(eta),
        )
        self._fly(None)

    def ignite(self, t_now: float) -> None:
        if self.release_t is None or self.ignite_t is not None:
            return
        self.ignite_t = t_now
        self._fly(t_now - self.release_t)
        if self.record is not None:
            self.record.ignition_s = t_now

    def _fly(self, ignition_s: float | None) -> None:
        assert self._state0 is not None
        curve = self.sc.motor if ignition_s is not None else None
        t_i = max(ignition_s or 0.0, 0.0)
        self._flight = fly(
            self._state0,
            np.array([t_i]),
            curve,
            self.sc.gravity_mps2,
            self.sc.terrain(),
            FlightConfig(record=True, coast_step_s=0.01, burn_step_s=0.005),
            bot_radius_m=self.truth.bot.radius_m,
        )
        assert self._flight.trajectory is not None
        self._run = self._flight.trajectory.run(0)
        if self.record is not None and self.release_t is not None and bool(self._flight.touched[0]):
            self.record.touchdown_s = self.release_t + float(self._flight.t_s[0])
            self.record.touchdown_p = self._flight.p[0].copy()
            self.record.touchdown_v = self._flight.v[0].copy()
        self._imu = ImuTruth(
            self._state0.q[0],
            self._state0.w_b[0],
            self.elevation_rad,
            self._pulse[0],
            self._pulse[1],
            self.stroke_s,
            curve,
            t_i,
            self.truth.bot.mass_kg,
            float(self._flight.t_s[0]),
            self.sc.gravity_mps2,
            np.zeros(3),
            self.sc.launcher_pose.azimuth_rad,
        )

    def _wheel_body_rate(self) -> FloatArray:
        """Body rate (3,) the wheels give the bot now, with this bot's slips."""
        r_bot, r_wheel = self.truth.bot.radius_m, self.lp.wheel_radius_m
        return body_rates(self.wheels[0], self.wheels[1], self._slips[0], self._slips[1], r_bot, r_wheel)[0]

    def _q_load_terrain(self) -> FloatArray:
        """The loading attitude (a launch-frame command) in the terrain frame."""
        return quat_mul(launch_to_terrain(self.sc.launcher_pose.azimuth_rad)[None, :], self.q_load[None, :])[0]

    # --- truth queries -----------------------------------------------------------------------
    def bot(self, t_now: float) -> BotTruth:
        if self.release_t is None or self._flight is None or self._state0 is None:
            # in the wheels, latch closed: the loader's attitude (the spin phase before the latch
            # opens is not modelled: the launcher times the latch to it)
            w = self._wheel_body_rate()
            return BotTruth(t_now, "loaded", np.zeros(3), np.zeros(3), self._q_load_terrain(), w)
        if t_now < self.release_t:  # in the stroke (or before it): spinning up to the exit attitude
            s0 = self._state0
            q = quat_mul(s0.q, quat_exp(s0.w_b * (t_now - self.release_t)))[0]
            return BotTruth(t_now, "loaded", np.zeros(3), np.zeros(3), q, s0.w_b[0].copy())
        tf = t_now - self.release_t
        fr = self._flight
        if tf >= fr.t_s[0]:
            return BotTruth(t_now, "landed", fr.p[0].copy(), np.zeros(3), fr.q[0].copy(), np.zeros(3))
        run = self._run
        assert run is not None
        k = int(np.clip(np.searchsorted(run["t"], tf) - 1, 0, run["t"].size - 2))
        t0, t1 = run["t"][k], run["t"][k + 1]
        u = (tf - t0) / max(t1 - t0, 1e-12)
        p = (1 - u) * run["p"][k] + u * run["p"][k + 1]
        v = (1 - u) * run["v"][k] + u * run["v"][k + 1]
        assert self._state0 is not None
        q = quat_mul(self._state0.q, quat_exp(self._state0.w_b * tf))[0]
        return BotTruth(t_now, "flying", p, v, q, self._state0.w_b[0].copy())

    def imu(self, t_now: float) -> tuple[FloatArray, FloatArray]:
        f, w = self.imu_samples(np.array([t_now]))
        return f[0], w[0]

    def imu_samples(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """True specific force and body rate (N, 3), body axes, at sim times t (N,)."""
        t = np.asarray(t, dtype=float)
        if self._imu is None or self.release_t is None:
            b = self.bot(float(t[0]) if t.size else 0.0)
            up = np.array([0.0, 0.0, self.sc.gravity_mps2])
            f = quat_rotate(quat_conj(b.q[None, :]), up[None, :])[0]
            return np.tile(f, (t.size, 1)), np.tile(b.w_b, (t.size, 1))
        return self._imu.sample(t - self.release_t)

    def cast(self, origin: FloatArray, direction: FloatArray, max_range_m: float) -> float:
        """Range along a unit ray to the terrain (inf when nothing is hit within max_range_m)."""
        return cast_one(self.sc.terrain(), origin, direction, max_range_m)

    def range_truth(self, azimuth_rad: float | None = None) -> float:
        """Range along the launcher's boresight (default azimuth: the launcher's)."""
        o = np.array(self.sc.launcher_pose.rangefinder_offset_m)
        az = self.sc.launcher_pose.azimuth_rad if azimuth_rad is None else azimuth_rad
        return cast_one(self.sc.terrain(), o, boresight(self.elevation_rad, az))
