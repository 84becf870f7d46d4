"""A whole simulated flight as the bot's IMU records it, with the real flight core in the loop.

The world (SimWorld) flies a plan's commands; the bot's LSM6DSOX (imu_model.ImuModel: per-unit
bias, white noise at the ODR, +/-16 g clipping, LSB quantization) samples the world's truth at the
ODR on its own free-running clock; the flight core (speer_bot.flight) is fed those samples in
blocks as bot_node feeds it, and when it orders ignition the world ignites at that sample's time,
so everything after it (burn, touchdown, rest) is the consequence of the core's own decision.

Used by the fixture script (test/fixtures/make_fixtures.py), the tests, and the timing
benchmark. Times are the world's clock (the latch opens at `release_at_s`); the true separation
is `release_at_s` + the stroke, returned with the log so the ideal ignition instant is known.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from speer_bot.flight.core import CoreConfig, FlightCore
from speer_bot.flight.imu_csv import write_csv
from speer_bot.flight.states import Ignition
from speer_common.ignition_plan import IgnitionPlan
from speer_common.plan import LaunchSolution
from speer_sim.dynamics.rigid_body import quat_conj, quat_rotate
from speer_sim.sensors.imu_model import ImuModel, ImuSpec
from speer_sim.world import scenario
from speer_sim.world.world import SimWorld

FloatArray = NDArray[np.float64]


@dataclass
class ImuLog:
    t_s: FloatArray  # (N,) the log's clock
    accel_mps2: FloatArray  # (N, 3) body-frame specific force
    gyro_radps: FloatArray  # (N, 3) body rates

    def to_csv(self, path: Path) -> None:
        write_csv(path, self.t_s, self.accel_mps2, self.gyro_radps)


@dataclass
class SimulatedFlight:
    log: ImuLog
    separation_t_s: float  # true separation (the bot leaving the tube) on the log's clock
    ignition: Ignition | None  # the core's order (None: it never fired)
    world: SimWorld
    core: FlightCore

    @property
    def ideal_ignition_t_s(self) -> float:
        """True separation + the ignition time in force (plan + accepted trim)."""
        assert self.core.plan is not None
        return self.separation_t_s + self.core.plan.ignition_time_s + self.core.trim_s


def _sample_times(t0: float, t1: float, odr_hz: float, phase: float) -> FloatArray:
    k = np.arange(0, math.ceil((t1 - t0) * odr_hz), dtype=np.float64)
    return np.asarray(t0 + (phase + k) / odr_hz, dtype=np.float64)


def launched_world(
    sc: scenario.Scenario, solution: LaunchSolution, *, seed: int = 0, noise: bool = True, release_at_s: float = 1.5
) -> SimWorld:
    """A world given the plan's commands as the launcher's backends send them, latch opened at
    release_at_s (world clock)."""
    from speer_sim.campaign.montecarlo import plan_loading_attitude

    world = SimWorld(sc, seed=seed, noise=noise)
    world.set_elevation(solution.launch_angle_rad)
    world.set_preload(float(world.truth.compression_m(solution.stepper_target_microsteps)))
    world.set_wheels(*solution.wheel_speeds_radps)
    world.load_attitude(plan_loading_attitude(solution))
    world.release(release_at_s)
    return world


def true_samples(world: SimWorld, t: FloatArray, spin_start_s: float) -> tuple[FloatArray, FloatArray]:
    """The world's true specific force and body rate at times t (what sim/imu_samples carries),
    resting before spin_start_s."""
    return _truth(world, t, spin_start_s)


def _truth(world: SimWorld, t: FloatArray, spin_start_s: float) -> tuple[FloatArray, FloatArray]:
    """The world's true specific force and rate at times t (world clock); before spin_start_s
    the bot rests in the launcher, not turning (the gyro calibration window)."""
    assert world._imu is not None and world.release_t is not None
    f, w = world._imu.sample(t - world.release_t)
    rest = t < spin_start_s
    if rest.any():
        q = world._imu.attitude(np.array([spin_start_s - world.release_t]))
        up = np.array([[0.0, 0.0, world.sc.gravity_mps2]])
        f[rest] = quat_rotate(quat_conj(q), up)[0]
        w[rest] = 0.0
    return f, w


def fly(
    sc: scenario.Scenario,
    solution: LaunchSolution,
    plan: IgnitionPlan,
    *,
    seed: int = 0,
    armed: bool = True,
    odr_hz: float = 1660.0,
    release_at_s: float = 1.5,
    spin_start_s: float = 0.6,
    after_touchdown_s: float = 4.0,
    block_s: float = 0.05,
    noise: bool = True,
    trim: tuple[float, float] | None = None,
    core_config: CoreConfig | None = None,
) -> SimulatedFlight:
    """Fly `solution`'s commands in the world with the core in the loop (module docstring).

    armed: arm the core before release. trim: (seconds after the detected exit when it arrives,
    new ignition time from separation) sent through core.trim as the link would deliver it."""
    world = launched_world(sc, solution, seed=seed, noise=noise, release_at_s=release_at_s)
    assert world.release_t is not None and world._flight is not None
    rng = np.random.default_rng(seed)
    imu = ImuModel.draw(ImuSpec(odr_hz=odr_hz), sc.noise, rng)
    phase = float(rng.uniform())
    noise_seed = int(rng.integers(2**31))
    t_end = world.release_t + float(world._flight.t_s[0]) + after_touchdown_s
    t = _sample_times(0.0, t_end + solution.burn_time_s, odr_hz, phase)

    def measure() -> tuple[FloatArray, FloatArray]:
        f, w = _truth(world, t, spin_start_s)
        a, g, _ac, _gc = imu.measure(f, w, np.random.default_rng(noise_seed))
        return a, g

    a, g = measure()
    core = FlightCore(core_config if core_config is not None else CoreConfig(odr_hz=odr_hz))
    core.load_plan(plan)
    blk = max(1, round(block_s * odr_hz))
    ignition: Ignition | None = None
    trim_sent = trim is None
    lo = 0
    while lo < t.size:
        if armed and lo == 0:
            core.arm(plan.plan_id)
        hi = min(t.size, lo + blk)
        res = core.step(t[lo:hi], a[lo:hi], g[lo:hi])
        if not trim_sent and trim is not None and math.isfinite(core.exit_t) and core.last_t - core.exit_t >= trim[0]:
            core.trim(plan.plan_id, trim[1], trim[1] - plan.ignition_time_s)
            trim_sent = True
        lo = hi
        if res.ignition is not None:
            ignition = res.ignition
            world.ignite(ignition.t_s)
            a2, g2 = measure()  # the burn and its touchdown follow from the core's own instant
            keep = t <= ignition.t_s
            a = np.where(keep[:, None], a, a2)
            g = np.where(keep[:, None], g, g2)
            t_end = world.release_t + float(world._flight.t_s[0]) + after_touchdown_s
            lo_end = int(np.searchsorted(t, t_end))
            t, a, g = t[:lo_end], a[:lo_end], g[:lo_end]
    return SimulatedFlight(ImuLog(t, a, g), float(world.release_t), ignition, world, core)
