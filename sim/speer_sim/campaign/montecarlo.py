"""Plan-and-fly Monte Carlo: the launcher measures the site with noisy range and elevation, plans
with the solver (finite model), and the bot flies that plan in the true world of the simulator.

Two copies of the hardware: the planner's (config/bot.yaml, config/launcher.yaml: what the solver
is told) and the world's truth (the same files with the scenario's `truth:` overrides, truth.py).
A plan reaches the world only as commands: stepper target, elevation, wheel speeds, loading
attitude, ignition time; masses, radii, spring and drum come from the truth.

Every noise source is drawn per run at the scenario's 1-sigma values (never below the hardware
floors, see noise.py). Solving is per run (a new measurement gives a new plan) and runs in worker
processes; the spring strokes and the 6-DOF flights are vectorised across all runs.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from speer_common.config_files import load_bot, load_launcher, read_yaml
from speer_common.loading import plan_loading_attitudes
from speer_common.paths import config_dir
from speer_common.plan import BotParams, InputError, LauncherParams, LaunchSite, LaunchSolution
from speer_launcher.flight_dynamics.air import VACUUM, Air, air_from_scenario
from speer_launcher.flight_dynamics.solver import SolverConfig
from speer_sim.campaign import baseline, executor, statistics
from speer_sim.campaign.bot_flight import fly_cores
from speer_sim.dynamics.flight import FlightConfig, FlightResult, fly
from speer_sim.dynamics.motor_draw import DrawnCurves, MotorDraws
from speer_sim.dynamics.rigid_body import BodyState, quat_exp, quat_mul, quat_rotate
from speer_sim.dynamics.spin_transfer import body_rates, elevation_turn, launch_to_terrain
from speer_sim.dynamics.spring_launch import LaunchResult, launch, loss_scale_for
from speer_sim.sensors.imu_model import G0
from speer_sim.sensors.raycast import cast
from speer_sim.world import scenario
from speer_sim.world.atmosphere import AeroDraws
from speer_sim.world.bot_timing import BotTimingParams, IgnitionCorrection
from speer_sim.world.truth import Truth

FloatArray = NDArray[np.float64]
LANDED_MPS = statistics.LANDED_MPS
SOFT_MPS = statistics.SOFT_MPS


@dataclass
class Draws:
    """Per-run noise draws (all arrays of length N)."""

    range_err_m: FloatArray
    elevation_err_rad: FloatArray
    efficiency_factor: FloatArray
    release_err_s: FloatArray
    slip0: FloatArray
    slip1: FloatArray
    launch_angle_err_rad: FloatArray
    roll_err_rad: FloatArray
    imu_phase: FloatArray  # bot IMU's first sample after the latch opens, in sample periods [0, 1)
    accel_bias_mps2: FloatArray  # (N, 3) bot accelerometer bias, body axes
    imu_seed: int  # the bot IMU's white noise
    # each bot's motor and igniter (motor_draw.py), drawn after the rest so their draws are unchanged
    motor_impulse_scale: FloatArray
    motor_burn_time_scale: FloatArray
    motor_shape: FloatArray  # (N, 2)
    igniter_delay_s: FloatArray
    # the bot's drag coefficient and the gusts (atmosphere.py), drawn last and only in air
    aero: AeroDraws | None = None

    @property
    def motor(self) -> MotorDraws:
        return MotorDraws(self.motor_impulse_scale, self.motor_burn_time_scale, self.motor_shape,
                          self.igniter_delay_s)

    @classmethod
    def none(cls, n: int) -> Draws:
        """No noise drawn: launcher exact, IMU without bias sampling in phase with the latch (its white
        noise at the hardware floor and its quantization remain, seeded); the rated motor, lit the
        lot's mean igniter delay after the igniter fires."""
        z = np.zeros(n)
        m = MotorDraws.nominal(n)
        return cls(z, z, np.ones(n), z, z, z, z, z, z, np.zeros((n, 3)), 0, m.impulse_scale, m.burn_time_scale,
                   m.shape, m.igniter_delay_s)

    @classmethod
    def draw(cls, sc: scenario.Scenario, n: int, rng: np.random.Generator) -> Draws:
        nz = sc.noise
        return cls(
            range_err_m=rng.normal(0.0, nz.range_m, n),
            elevation_err_rad=rng.normal(0.0, math.radians(nz.elevation_deg), n),
            efficiency_factor=1.0 + rng.normal(0.0, nz.spring_efficiency_rel, n),
            release_err_s=rng.normal(0.0, nz.release_timing_s, n),
            slip0=rng.normal(0.0, nz.wheel_slip_rel, n),
            slip1=rng.normal(0.0, nz.wheel_slip_rel, n),
            launch_angle_err_rad=rng.normal(0.0, math.radians(nz.launch_angle_deg), n),
            roll_err_rad=rng.normal(0.0, math.radians(nz.cone_phase_deg), n),
            imu_phase=rng.uniform(0.0, 1.0, n),
            accel_bias_mps2=rng.normal(0.0, nz.accel_bias_mg * 1e-3 * G0, (n, 3)),
            imu_seed=int(rng.integers(2**31)),
            **_motor_fields(MotorDraws.draw(nz, n, rng)),
            aero=AeroDraws.draw(nz.drag_cd_rel, sc.atmosphere.wind, n, rng, FlightConfig().max_time_s)
            if sc.atmosphere.present else None,
        )


def _motor_fields(m: MotorDraws) -> dict[str, FloatArray]:
    return {"motor_impulse_scale": m.impulse_scale, "motor_burn_time_scale": m.burn_time_scale,
            "motor_shape": m.shape, "igniter_delay_s": m.igniter_delay_s}


@dataclass
class FlownBatch:
    plans: list[LaunchSolution | None]
    feasible: NDArray[np.bool_]
    result: FlightResult
    touchdown_speed_mps: FloatArray
    landing_error_m: FloatArray
    spin_axis_error_rad: FloatArray
    launch_speed_mps: FloatArray
    clock_error_s: FloatArray  # bot's detected tube exit - true separation; NaN: no launch detected
    exit_attitude: FloatArray  # (N, 4) body -> terrain at tube exit (identity where not flown)
    timing: BotTimingParams


@dataclass
class MonteCarloResult:
    scenario: str
    runs: int
    seed: int
    finite: FlownBatch
    baseline: FlownBatch | None
    wall_time_s: float
    solve_time_s: float
    fly_time_s: float
    los: LineOfSight
    require_line_of_sight: bool = False
    notes: list[str] = field(default_factory=list)


def launcher_params() -> LauncherParams:
    """The planner's launcher: config/launcher.yaml (strict: unknown keys are refused; the config
    tree is looked up at this call)."""
    return load_launcher(config_dir() / "launcher.yaml")


def bot_params() -> BotParams:
    """The planner's bot: config/bot.yaml."""
    return load_bot(config_dir() / "bot.yaml")


def measure(sc: scenario.Scenario, d: Draws) -> tuple[FloatArray, FloatArray]:
    """Noisy (range, elevation) of the nominal site for each run, from the rangefinder's origin.

    The model is the straight line to the site from the sensor head's rangefinder pointed at it
    (speer_common/sensor_head.py), whether or not it could see it: line_of_sight() casts that ray,
    and run(require_line_of_sight=True) counts the blocked runs as failed.
    """
    x, y, z = sc.target_point()
    o = rangefinder_origin(sc)
    dx, dy, dz = x - o[0], y - o[1], z - o[2]
    r_true = math.sqrt(dx * dx + dy * dy + dz * dz)
    el_true = math.atan2(dz, math.hypot(dx, dy))
    return r_true + d.range_err_m, el_true + d.elevation_err_rad


def map_site(sc: scenario.Scenario, height_err_m: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(range, elevation) from the rangefinder's origin of the nominal site with its height off by
    height_err_m per run: a site taken from a height map (no ranging; the planner's input form)."""
    x, y, z = sc.target_point()
    o = rangefinder_origin(sc)
    dx, dy = x - o[0], y - o[1]
    dz = z + np.asarray(height_err_m, dtype=float) - o[2]
    return np.sqrt(dx * dx + dy * dy + dz * dz), np.arctan2(dz, math.hypot(dx, dy))


LOS_TOLERANCE_M = 1.0  # a ray stopping this much short of the site is blocked, not grazing the floor
LOS_NOTE = (
    "line of sight: the measurement model is the straight line to the site; the rangefinder's ray at "
    "each run's elevation is also cast into the terrain from the sensor head (config/sensor_head.yaml). "
    f"Blocked = it hits something more than {LOS_TOLERANCE_M:g} m short of the site (the lip hides the "
    "floor from a sensor too far back or too low). "
    "Default numbers: the site known some other way; --require-line-of-sight counts blocked runs as failed."
)


@dataclass
class LineOfSight:
    site_range_m: float  # straight line from the rangefinder to the nominal site
    nominal_hit_m: float  # first terrain hit along that line (inf: none)
    nominal_blocked: bool
    blocked: NDArray[np.bool_]  # (N,) each run's measured ray stops short of the site

    @property
    def blocked_fraction(self) -> float:
        return float(np.mean(self.blocked)) if self.blocked.size else 0.0


def rangefinder_origin(sc: scenario.Scenario) -> FloatArray:
    """The rangefinder's optical origin with the sensor head pointed at the nominal site."""
    head = sc.sensor_head
    return head.rangefinder_origin(*head.point_at(np.array(sc.target_point())))


def line_of_sight(sc: scenario.Scenario, elevations_rad: FloatArray) -> LineOfSight:
    """Cast the nominal line and every run's measured ray (site azimuth, noisy elevation) from the
    sensor head's rangefinder."""
    x, y, z = sc.target_point()
    o = rangefinder_origin(sc)
    los = np.array([x, y, z]) - o
    r_site = float(np.linalg.norm(los))
    terrain = sc.terrain()
    max_r = r_site + 10.0 * LOS_TOLERANCE_M
    hit0 = float(cast(terrain, o, (los / r_site)[None, :], max_r)[0])
    az = math.atan2(los[1], los[0])
    el = np.asarray(elevations_rad, dtype=float)
    dirs = np.stack([np.cos(el) * math.cos(az), np.cos(el) * math.sin(az), np.sin(el)], axis=-1)
    hits = cast(terrain, o, dirs, max_r) if el.size else np.zeros(0)
    short = r_site - LOS_TOLERANCE_M
    return LineOfSight(r_site, hit0, hit0 < short, hits < short)


# --- planning (worker processes) -----------------------------------------------------------------

_W: dict[str, Any] = {}


def _init_worker(
    scenario_source: str,
    model: str,
    launcher: LauncherParams | None = None,
    config: SolverConfig | None = None,
    bot: BotParams | None = None,
) -> None:
    sc = scenario.load(scenario_source)
    _W["sc"] = sc
    # the launcher's own reading of the scenario's air keys (its solver never sees the world's model)
    _W["air"] = planner_air(sc)
    _W["motor"] = sc.motor_file  # the file the scenario resolved, so planner and world fly one motor
    _W["config"] = replace(config, model=model) if config is not None else SolverConfig(model=model)
    _W["launcher"] = launcher if launcher is not None else launcher_params()
    _W["bot"] = bot if bot is not None else bot_params()


def _solve_chunk(args: tuple[FloatArray, FloatArray, float | None]) -> list[LaunchSolution | None]:
    from speer_launcher.flight_dynamics.solver import solve

    ranges, elevs, angle = args
    sc = _W["sc"]
    out: list[LaunchSolution | None] = []
    for r, el in zip(ranges, elevs, strict=True):
        try:  # the rover has turned to the site: it lies in the launch plane (sensor_head.py)
            site = LaunchSite(*sc.sensor_head.launch_plane_site(float(r), float(el)))
            sol = solve(
                site,
                sc.geometry,
                _W["motor"],
                gravity_mps2=sc.gravity_mps2,
                angle_rad=angle,
                bot=_W["bot"],
                launcher=_W["launcher"],
                config=_W["config"],
                air=_W["air"],
            )
        except InputError:
            sol = None
        out.append(sol)
    return out


def planner_air(sc: scenario.Scenario) -> Air:
    """The air the launcher's solver plans in: its own reading of the scenario file's body and
    atmosphere keys (flight_dynamics/air.py), the vacuum for a scenario built in memory on the Moon."""
    if not Path(sc.source).is_file():
        if sc.atmosphere.present:
            raise InputError(f"{sc.source}: the solver reads the air from the scenario file, and there is none")
        return VACUUM
    return air_from_scenario(read_yaml(sc.source))


def plan_all(
    sc: scenario.Scenario,
    ranges: FloatArray,
    elevs: FloatArray,
    model: str,
    angle: float | None,
    workers: int,
    launcher: LauncherParams | None = None,
    config: SolverConfig | None = None,
    bot: BotParams | None = None,
) -> list[LaunchSolution | None]:
    """Solve every run's measurement. launcher, bot: what the solver is told (default the config
    files); config: solver options (its model is replaced by `model`)."""
    n = ranges.size
    chunks = np.array_split(np.arange(n), workers * 4) if workers > 1 and n >= 64 else [np.arange(n)]
    parts = executor.run_tasks(_solve_chunk, [(ranges[c], elevs[c], angle) for c in chunks], workers=workers,
                               initializer=_init_worker, initargs=(sc.source, model, launcher, config, bot))
    return [p for part in parts for p in part]


def nominal_angle(
    sc: scenario.Scenario,
    model: str = "finite",
    launcher: LauncherParams | None = None,
    config: SolverConfig | None = None,
    bot: BotParams | None = None,
) -> float | None:
    """The launcher's angle choice for the nominal site (auto), kept for the noisy re-plans."""
    r, el = measure(sc, Draws.none(1))
    _init_worker(sc.source, model, launcher, config, bot)
    sols = _solve_chunk((r, el, None))
    s = sols[0]
    return s.launch_angle_rad if s is not None and s.feasible else None


# --- flying -----------------------------------------------------------------------------------


@dataclass
class ExitState:
    """What the world knows as each flown run leaves the tube, for a closed-loop harness to measure
    (closed_loop.py); index: the runs flown (into the batch), the arrays are per flown run."""

    index: NDArray[np.intp]
    plans: list[LaunchSolution]
    stroke: LaunchResult
    launch_angle_rad: FloatArray  # true tube elevation
    azimuth_rad: float
    q_exit: FloatArray  # (M, 4) body -> terrain at separation
    w_b: FloatArray  # (M, 3) true body rate
    gravity_mps2: float


# seconds added to each flown run's planned ignition time (s since separation); see fly_plans
ExitHook = Callable[[ExitState], FloatArray]


def _fly_split(
    state: BodyState,
    t_ign: FloatArray,
    lit: NDArray[np.bool_],
    sc: scenario.Scenario,
    cfg: FlightConfig | None,
    bot_radius_m: float,
    motors: MotorDraws,
    aero: AeroDraws | None = None,
) -> FlightResult:
    """Fly the runs with lit motors, each with its own drawn motor (t_ign: thrust onset), and the
    others with none (ignition NaN). aero: each run's drag draws (None: nominal, where there is air)."""
    n = lit.size
    air = aero if aero is not None else AeroDraws.nominal(n)
    if lit.all():
        return fly(state, t_ign, DrawnCurves(sc.motor, motors), sc.gravity_mps2, sc.terrain(), cfg,
                   bot_radius_m=bot_radius_m, aero=sc.aero(air, bot_radius_m))
    out = FlightResult.unflown(n)
    for mask, is_lit in ((lit, True), (~lit, False)):
        k = np.nonzero(mask)[0]
        if k.size == 0:
            continue
        t_k = t_ign[k] if is_lit else np.zeros(k.size)
        curve = DrawnCurves(sc.motor, motors.select(k)) if is_lit else None
        r = fly(state.select(k), t_k, curve, sc.gravity_mps2, sc.terrain(), cfg, bot_radius_m=bot_radius_m,
                aero=sc.aero(air.select(k), bot_radius_m))
        out.touched[k], out.t_s[k], out.p[k], out.v[k], out.q[k], out.m[k] = r.touched, r.t_s, r.p, r.v, r.q, r.m
        out.ignition_s[k] = r.ignition_s if is_lit else np.nan
    return out


def fly_plans(
    sc: scenario.Scenario,
    plans: list[LaunchSolution | None],
    d: Draws,
    truth: Truth | None = None,
    cfg: FlightConfig | None = None,
    timing: BotTimingParams | None = None,
    correction: IgnitionCorrection | None = None,
    exit_hook: ExitHook | None = None,
    core_workers: int | None = None,
) -> FlownBatch:
    """Fly every feasible plan in the true world (truth: default the scenario's); infeasible runs
    fly nothing and count as failed. Only the plan's commands are read, never its bot or launcher.
    The bot's real flight core flies each run on its simulated IMU (bot_flight.py; timing: default
    the scenario's; correction: seconds added to each run's ignition, none by default). exit_hook: the
    closed loop's measurement of the launch and the trim it uplinks (closed_loop.py), none by default;
    the trim reaches the core as the launcher's command would (1 s after the bot's detected exit,
    through its bounds and deadline: core.trim). core_workers: processes for the cores
    (bot_flight.fly_cores; 1 inside a campaign worker, which is already one of a pool)."""
    tr = truth if truth is not None else sc.truth
    bt = timing if timing is not None else sc.bot_timing
    lt = tr.launcher
    n = len(plans)
    feasible = np.array([p is not None and p.feasible for p in plans])
    idx = np.nonzero(feasible)[0]
    m = idx.size
    speed = np.full(n, np.nan)
    err = np.full(n, np.nan)
    axis_err = np.full(n, np.nan)
    v0s = np.full(n, np.nan)
    clock = np.full(n, np.nan)
    if m == 0:
        q_exit = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        return FlownBatch(plans, feasible, FlightResult.unflown(n), speed, err, axis_err, v0s, clock, q_exit, bt)
    ps: list[LaunchSolution] = [p for p in (plans[i] for i in idx) if p is not None]
    # commands, limited by the real actuators (cable travel, servo speed)
    theta = np.array([p.launch_angle_rad for p in ps]) + d.launch_angle_err_rad[idx]
    steps = np.array([float(p.stepper_target_microsteps) for p in ps])
    compression = tr.compression_m(steps)
    w = np.clip(np.array([p.wheel_speeds_radps for p in ps]), -lt.wheel_max_speed_radps, lt.wheel_max_speed_radps)
    # the drawn efficiency scales the stroke's friction and drag (spring_launch.loss_scale_for)
    sp = tr.spring()
    loss = loss_scale_for(lt.spring_efficiency * d.efficiency_factor[idx], sp)
    mass = np.full(m, tr.bot.mass_kg)
    stroke = launch(sp, compression, theta, mass, sc.gravity_mps2, loss_scale=loss, record_pulse=True)
    v0 = stroke.speed_mps
    # the plan is in the launch frame; the world flies in the terrain frame (spin_transfer.py)
    az = sc.launcher_pose.azimuth_rad
    q_az = np.broadcast_to(launch_to_terrain(az), (m, 4))
    dirn = np.stack([np.cos(theta) * math.cos(az), np.cos(theta) * math.sin(az), np.sin(theta)], axis=-1)
    # the bot is held in the tube: the tube's elevation error turns it too (about the launch frame's y)
    q0 = quat_mul(q_az, quat_mul(elevation_turn(d.launch_angle_err_rad[idx]), plan_loading_attitudes(ps)))
    w_b = body_rates(w[:, 0], w[:, 1], d.slip0[idx], d.slip1[idx], tr.bot.radius_m, lt.wheel_radius_m)
    # loading roll error about the thrust axis; then the latch opens dt off the command while the
    # wheels keep spinning the bot, so it leaves the tube advanced by w dt. Its ignition clock starts
    # at the launch it senses itself, not at the command: nothing shifts the ignition to undo w dt.
    q0 = quat_mul(q0, quat_exp(np.array([0.0, 0.0, 1.0]) * d.roll_err_rad[idx][:, None]))
    q0 = quat_mul(q0, quat_exp(w_b * d.release_err_s[idx][:, None]))
    state = BodyState(p=np.zeros((m, 3)), v=dirn * v0[:, None], q=q0, w_b=w_b, m=mass.copy())
    rng_imu = np.random.default_rng(d.imu_seed)
    imu_args = (stroke, theta, az, q0, w_b, sc.gravity_mps2, bt, sc.noise, d.imu_phase[idx], d.accel_bias_mps2[idx])
    if exit_hook is None:
        runs = fly_cores(*imu_args, rng_imu, ps, workers=core_workers)
    else:  # the launcher measures the launch from the world, so the cores fly once, trims and all
        plan_ign = np.array([p.ignition_time_s for p in ps])
        trim = exit_hook(ExitState(idx, ps, stroke, theta, az, q0, w_b, sc.gravity_mps2))
        runs = fly_cores(*imu_args, rng_imu, ps, trim_ignition_s=plan_ign + trim, workers=core_workers)
    det = runs.detection
    t_fire = runs.ignition_s + (correction(det) if correction is not None else 0.0)
    # the core fires the igniter; thrust starts this unit's igniter delay later
    motors = d.motor.select(idx)
    t_ign = t_fire + motors.igniter_delay_s
    # a bot that never detects its launch never ignites (inhibit): it coasts, motor unlit, and
    # counts as failed (no touchdown speed, no landing error)
    res = _fly_split(state, t_ign, det.launch_detected, sc, cfg, tr.bot.radius_m, motors,
                     d.aero.select(idx) if d.aero is not None else None)
    tx, ty, _tz = sc.target_point()
    ok = res.touched & det.launch_detected
    speed[idx] = np.where(ok, res.speed_mps, np.nan)
    clock[idx] = det.exit_error_s
    err[idx] = np.where(det.launch_detected, np.hypot(res.p[:, 0] - tx, res.p[:, 1] - ty), np.nan)
    ax = np.array([p.thrust_axis_rad for p in ps])
    a = quat_rotate(q_az, np.stack([np.cos(ax), np.zeros(m), np.sin(ax)], axis=-1))  # plan's axis, terrain frame
    w_i = quat_rotate(q0, w_b)
    cosang = np.sum(w_i * a, axis=-1) / np.maximum(np.linalg.norm(w_i, axis=-1), 1e-12)
    axis_err[idx] = np.arccos(np.clip(np.abs(cosang), -1.0, 1.0))
    v0s[idx] = v0
    full = FlightResult.unflown(n)
    full.touched[idx] = res.touched
    full.t_s[idx] = res.t_s
    full.p[idx] = res.p
    full.v[idx] = res.v
    full.q[idx] = res.q
    full.m[idx] = res.m
    full.ignition_s[idx] = res.ignition_s
    q_exit = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    q_exit[idx] = q0
    return FlownBatch(plans, feasible, full, speed, err, axis_err, v0s, clock, q_exit, bt)


def run(
    scenario_name: str,
    runs: int,
    seed: int,
    workers: int = 2,
    with_baseline: bool = True,
    angle_mode: str = "nominal",
    cfg: FlightConfig | None = None,
    launcher: LauncherParams | None = None,
    solver: SolverConfig | None = None,
    bot: BotParams | None = None,
    hardware: dict[str, float] | None = None,
    require_line_of_sight: bool = False,
) -> MonteCarloResult:
    """launcher, bot: what the planner is told (default config/launcher.yaml, config/bot.yaml);
    the world flies the scenario's truth. hardware: LauncherParams fields of the launcher as built
    (`--set`), applied to the planner's launcher and to the truth alike. solver: solver options for
    both plans (each plan's model is set here). require_line_of_sight: runs whose rangefinder ray is
    blocked short of the site count as failed (default: the site is known some other way)."""
    t0 = time.perf_counter()
    sc = scenario.load(scenario_name)
    hw = dict(hardware or {})
    lp = replace(launcher if launcher is not None else launcher_params(), **hw)
    truth = sc.truth.with_launcher(hw)
    rng = np.random.default_rng(seed)
    d = Draws.draw(sc, runs, rng)
    ranges, elevs = measure(sc, d)
    los = line_of_sight(sc, elevs)
    notes: list[str] = []
    angle = nominal_angle(sc, launcher=lp, config=solver, bot=bot) if angle_mode == "nominal" else None
    if angle_mode == "nominal":
        notes.append(
            "launch angle: auto choice for the nominal site, kept for every noisy re-plan"
            if angle is not None
            else "nominal site infeasible: each run plans its own angle"
        )
    ts = time.perf_counter()
    plans = plan_all(sc, ranges, elevs, "finite", angle, workers, lp, solver, bot)
    base_plans: list[LaunchSolution | None] = []
    if with_baseline:
        raw = plan_all(sc, ranges, elevs, "impulsive", angle, workers, lp, solver, bot)
        base_plans = [baseline.realise(p) if p is not None else None for p in raw]
    t_solve = time.perf_counter() - ts
    tf = time.perf_counter()
    fin = fly_plans(sc, plans, d, truth, cfg)
    base = fly_plans(sc, base_plans, d, truth, cfg) if with_baseline else None
    t_fly = time.perf_counter() - tf
    wall = time.perf_counter() - t0
    return MonteCarloResult(sc.name, runs, seed, fin, base, wall, t_solve, t_fly, los, require_line_of_sight, notes)


def _stats(b: FlownBatch, failed: NDArray[np.bool_] | None = None) -> dict[str, Any]:
    """failed: runs counted as failed whatever they flew (blocked line of sight when required)."""
    reasons: dict[str, int] = {}
    for p in b.plans:
        if p is None:
            reasons["input error"] = reasons.get("input error", 0) + 1
        elif not p.feasible:
            key = re.sub(r"\d+(\.\d+)?", "#", p.reason.split(";")[0])[:80]
            reasons[key] = reasons.get(key, 0) + 1
    return statistics.flown_stats(b.touchdown_speed_mps, b.landing_error_m, b.feasible, b.clock_error_s, reasons,
                                  b.timing, failed)


def summary(r: MonteCarloResult) -> dict[str, Any]:
    out: dict[str, Any] = {"scenario": r.scenario, "seed": r.seed}
    failed = r.los.blocked if r.require_line_of_sight else None
    out.update(_stats(r.finite, failed))
    out["line_of_sight"] = statistics.line_of_sight_summary(r.los, r.require_line_of_sight, LOS_NOTE)
    out["runs_per_s"] = r.runs / r.wall_time_s if r.wall_time_s > 0 else None
    out["wall_time_s"] = r.wall_time_s
    out["solve_time_s"] = r.solve_time_s
    out["fly_time_s"] = r.fly_time_s
    if r.baseline is not None:
        b = _stats(r.baseline, failed)
        b["rule"] = baseline.RULE
        out["baseline"] = b
    out["notes"] = r.notes
    return out
