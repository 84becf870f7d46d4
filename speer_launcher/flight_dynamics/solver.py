"""Trajectory solver: from a measured landing site to a complete launch plan.

Models (SolverConfig.model):
- `finite`: the real curve burns for its burn time with mass flow and gravity (burn.py). The plan
  brings the bot's centre to rest at a rest height above floor contact (one bot radius above the
  site) exactly when the burn ends; the bot then falls the rest height freely. The unknowns are v0,
  the ignition time t_i, the axis angle beta and the cone angle phi; the spin rate is picked first
  (least side impulse within the wheel-servo limit) and the cone phase alpha0 is set so that the
  curve's residual side impulse ends up in the launch plane (y velocity nulled at burn end), where
  the choice of beta and phi absorbs it instead of leaving it as touchdown speed.
  Contact is planned, not assumed: the D12's tail-off drops below the bot's weight, so a path that
  is at rest at burn end was rising just before and dips below its end height earlier in the burn.
  Aimed at the floor itself it would touch down ~50 ms before burn end, with the side thrust's last
  swing not yet done (an out-of-plane velocity the phase only nulls at burn end). The rest height is
  therefore raised by that dip (plus burn_floor_clearance_m) so first contact is the free fall after
  burn-out; SolverConfig.stop_height_m adds a deliberate hover margin on top. The launch speed is the
  one the *commanded* stepper target gives (whole microsteps), and t_i is re-solved for it.
- `impulsive`: the whole impulse at floor contact; net delta-v from the rocket equation,
  cos(phi) = |v_impact| / (c ln(m0 / (m0 - m_p))).
  These two models leave predicted_touchdown_speed_mps NaN (JSON null): they assume the velocity
  is nulled at contact, which is the idealisation, not a prediction.
- `paper`: the paper's idealisation: impulsive, ideal spring x = v0 sqrt(m / k), point mass (no
  radius), motor taken as 20 N*s, phi = arccos(m v_f / J) (its eq. for J_net); its maximum depth
  (123.5 m) is reproduced by the rocket equation on its 24.93 g of propellant (envelope.py).

Time origin: separation, the bot leaving the tube. The coast (ballistics.state_at) starts at the
tube exit (the launch-frame origin) at t = 0 with the speed the spring's energy balance gives there
(spring.py: the stroke, before t = 0, is inside the balance), so ignition_time_s and coast_time_s
count from separation.

Conventions are those of coning.py (the contract with the simulator): the thrust direction t
seconds after ignition is cos(phi) a + sin(phi) (cos(alpha0 + omega t) p + sin(alpha0 + omega t) a x p),
a at beta from +x toward +z, p = a turned +90 deg in the launch plane, a x p = -y.
Infeasible targets come back as LaunchSolution(feasible=False, reason=...) naming every limit hit;
malformed input raises InputError.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from speer_common.motor import Motor, default_motor_dir, read_eng
from speer_common.plan import (
    BotParams,
    InputError,
    LauncherParams,
    LaunchSite,
    LaunchSolution,
    PitGeometry,
    require_finite,
)
from speer_launcher.flight_dynamics import ballistics, coning, spring
from speer_launcher.flight_dynamics.burn import BurnTables, burn_tables

MODELS = ("finite", "impulsive", "paper")
DEFAULT_PIT_WIDTH_M = 65.0  # far wall this far past the lip when none is given (Marius Hills hole, Haruyama 2009)
G0 = 9.80665
MAX_GRAVITY_MPS2 = 100.0  # 10 g: no body SPEER could fly on; beyond it the arithmetic overflows
MAX_DISTANCE_M = 1.0e9  # sites, lips and depths beyond this are not pits (and overflow the coast maths)


@dataclass(frozen=True)
class SolverConfig:
    """Solver tuning; config/solver.yaml documents each value."""

    model: str = "finite"
    min_lip_clearance_m: float = 0.0  # gap between the bot's surface and the lip, required
    lip_crossing_margin_m: float = 0.25  # paper-style (lip, depth) targets pass this far over the lip
    auto_min_lip_clearance_m: float = 0.5  # `auto` angle keeps at least this gap
    auto_spring_margin: float = 0.10  # `auto` angle leaves this share of spring travel and force unused
    angle_step_deg: float = 1.0
    min_turns_per_burn: float = 1.0  # spin floor for gyroscopic stiffness: omega >= 2 pi n / burn
    spin_direction: int = 1
    max_touchdown_speed_mps: float = 0.5  # predicted touchdown above this is a refusal
    paper_impulse_ns: float = 20.0
    paper_propellant_kg: float = 0.02493  # paper Fig. "fuel": 24.93 g at Isp 81.78 s
    tolerance_m: float = 1e-7
    max_iterations: int = 50
    motor_dir: str | None = None  # the recommendation's motor library; None: <config dir>/motors when used
    recommend_motor: bool = True
    stop_height_m: float = 0.0  # finite: rest at burn end this high above floor contact, then free fall
    burn_floor_clearance_m: float = 1.0e-4  # finite: the burn's lowest point stays this far above the floor

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise InputError(f"model must be one of {', '.join(MODELS)}, got {self.model!r}")
        if self.spin_direction not in (1, -1):
            raise InputError(f"spin_direction must be +1 or -1, got {self.spin_direction!r}")
        for name in ("min_lip_clearance_m", "lip_crossing_margin_m", "auto_min_lip_clearance_m"):
            require_finite(name, getattr(self, name))
        require_finite("angle_step_deg", self.angle_step_deg, positive=True)
        if not 0.0 <= require_finite("auto_spring_margin", self.auto_spring_margin) < 1.0:
            raise InputError(f"auto_spring_margin must be within [0, 1), got {self.auto_spring_margin}")
        require_finite("min_turns_per_burn", self.min_turns_per_burn, non_negative=True)
        require_finite("max_touchdown_speed_mps", self.max_touchdown_speed_mps, positive=True)
        require_finite("stop_height_m", self.stop_height_m, non_negative=True)
        require_finite("burn_floor_clearance_m", self.burn_floor_clearance_m, non_negative=True)


@dataclass(frozen=True)
class _Context:
    site: LaunchSite
    geometry: PitGeometry
    motor: Motor  # the motor as modelled (paper: taken as 20 N*s)
    g: float
    bot: BotParams
    launcher: LauncherParams
    config: SolverConfig
    rest_height_m: float = 0.0  # finite: burn-end rest point above floor contact
    impulse_lower_bound: bool = False  # finite: the need is past the burn tables' largest motor

    @property
    def radius(self) -> float:
        return 0.0 if self.config.model == "paper" else self.bot.radius_m

    @property
    def target_z(self) -> float:
        """Height of the bot's centre at rest on the site (floor contact)."""
        return self.site.z_m + self.radius

    @property
    def aim_z(self) -> float:
        """Height of the bot's centre at burn end (finite model)."""
        return self.target_z + self.rest_height_m


@dataclass
class _Burn:
    """Unknowns and derived aim of a finite-burn plan."""

    v0: float
    t_ign: float
    beta: float
    phi: float
    phase: float
    omega: float
    scale: float = 1.0
    sigma: int = 1  # which of the two in-plane phasings of the side impulse


# ---------------------------------------------------------------- validation


def _check_inputs(g: float, bot: BotParams, launcher: LauncherParams, motor: Motor) -> float:
    """Gravity, and the bot against its motor. BotParams and LauncherParams validate their own
    fields when built (plan.py), so a launcher here is already a possible one."""
    g = require_finite("gravity_mps2", g, positive=True)
    if g > MAX_GRAVITY_MPS2:
        raise InputError(f"gravity_mps2 must be <= {MAX_GRAVITY_MPS2:g} m/s^2, got {g}")
    if not isinstance(bot, BotParams) or not isinstance(launcher, LauncherParams):
        raise InputError("bot must be a BotParams and launcher a LauncherParams")
    if bot.mass_kg <= motor.propellant_mass_kg:
        raise InputError(f"bot mass_kg {bot.mass_kg} must exceed the motor's propellant {motor.propellant_mass_kg} kg")
    return g


def _paper_motor(motor: Motor, config: SolverConfig) -> Motor:
    m = motor.scaled(
        config.paper_impulse_ns / motor.total_impulse_ns, name=f"{motor.name}@{config.paper_impulse_ns:g}Ns"
    )
    return replace(m, propellant_mass_kg=config.paper_propellant_kg)


# ---------------------------------------------------------------- public API


def solve(
    site: LaunchSite,
    geometry: PitGeometry,
    motor: Motor,
    *,
    gravity_mps2: float,
    angle_rad: float | None = None,
    bot: BotParams | None = None,
    launcher: LauncherParams | None = None,
    config: SolverConfig | None = None,
) -> LaunchSolution:
    """Plan a launch to a floor site (x, z in the launch frame). angle_rad None = auto."""
    bot = bot or BotParams()
    launcher = launcher or LauncherParams()
    config = config or SolverConfig()
    if not isinstance(site, LaunchSite) or not isinstance(geometry, PitGeometry):
        raise InputError("site must be a LaunchSite and geometry a PitGeometry")
    g = _check_inputs(gravity_mps2, bot, launcher, motor)
    radius = 0.0 if config.model == "paper" else bot.radius_m
    if max(site.x_m, -site.z_m) > MAX_DISTANCE_M:
        raise InputError(f"site x_m, z_m must be within {MAX_DISTANCE_M:g} m, got ({site.x_m}, {site.z_m})")
    if site.z_m + radius >= 0.0:
        raise InputError(f"site z_m must be more than the bot radius ({radius:g} m) below the launcher, got {site.z_m}")
    modelled = _paper_motor(motor, config) if config.model == "paper" else motor
    ctx = _Context(site, geometry, modelled, g, bot, launcher, config)
    if angle_rad is not None:
        th = require_finite("launch angle", angle_rad)
        _check_angle(th, launcher)
        return _plan_at_angle(ctx, th)
    return _auto(lambda th: ctx, launcher, config, g)


def solve_lip_depth(
    lip_distance_m: float,
    depth_m: float,
    motor: Motor,
    *,
    gravity_mps2: float,
    angle_rad: float | None = None,
    far_wall_distance_m: float | None = None,
    bot: BotParams | None = None,
    launcher: LauncherParams | None = None,
    config: SolverConfig | None = None,
) -> LaunchSolution:
    """The paper's case: pass over the lip at distance d and land on the floor h below.

    The site is where that coast meets the floor; the `paper` model passes exactly through (d, 0)
    as the paper does, the real models pass lip_crossing_margin_m above the bot's radius.
    """
    bot = bot or BotParams()
    launcher = launcher or LauncherParams()
    config = config or SolverConfig()
    d = require_finite("lip_distance_m", lip_distance_m, positive=True)
    h = require_finite("depth_m", depth_m, positive=True)
    if max(d, h) > MAX_DISTANCE_M:
        raise InputError(f"lip_distance_m and depth_m must be within {MAX_DISTANCE_M:g} m, got {d}, {h}")
    far = (
        d + DEFAULT_PIT_WIDTH_M
        if far_wall_distance_m is None
        else require_finite("far_wall_distance_m", far_wall_distance_m, positive=True)
    )
    geometry = PitGeometry(lip_distance_m=d, floor_depth_m=h, far_wall_distance_m=far)
    g = _check_inputs(gravity_mps2, bot, launcher, motor)
    modelled = _paper_motor(motor, config) if config.model == "paper" else motor
    radius = 0.0 if config.model == "paper" else bot.radius_m
    if h <= radius:
        raise InputError(f"depth_m {h} must exceed the bot radius ({radius:g} m)")
    crossing = 0.0 if config.model == "paper" else radius + config.lip_crossing_margin_m

    def context(th: float) -> _Context:
        _v0, x = ballistics.lip_crossing_site(d, crossing, -h + radius, th, g)
        return _Context(LaunchSite(x, -h), geometry, modelled, g, bot, launcher, config)

    if angle_rad is not None:
        th = require_finite("launch angle", angle_rad)
        _check_angle(th, launcher)
        return _plan_at_angle(context(th), th)
    return _auto(context, launcher, config, g)


def _check_angle(th: float, launcher: LauncherParams) -> None:
    if not launcher.min_launch_angle_rad - 1e-12 <= th <= launcher.max_launch_angle_rad + 1e-12:
        raise InputError(
            f"launch angle {math.degrees(th):.2f} deg outside the launcher's "
            f"{math.degrees(launcher.min_launch_angle_rad):.1f}-{math.degrees(launcher.max_launch_angle_rad):.1f} deg"
        )


def _spring_use(ctx: _Context, compression_m: float) -> float:
    """Largest share of the launcher's spring travel and force limits a compression uses."""
    la = ctx.launcher
    return max(compression_m / la.max_compression_m, la.spring_constant_npm * compression_m / la.max_spring_force_n)


def _compression(ctx: _Context, v0: float, th: float) -> float:
    if ctx.config.model == "paper":
        return spring.ideal_compression(v0, ctx.bot.mass_kg, ctx.launcher.spring_constant_npm)
    return spring.compression_for_speed(v0, th, ctx.g, ctx.bot, ctx.launcher)


def _auto(
    context: Callable[[float], _Context], launcher: LauncherParams, config: SolverConfig, g: float
) -> LaunchSolution:
    """Least arrival-time sensitivity to v0 among angles that clear the lip with margin and leave
    config.auto_spring_margin of the spring's travel and force unused.

    Candidates are ranked on the ballistic coast (cheap) by the key (short of the lip margin,
    into the spring margin, sensitivity, angle), then planned in that order; the first feasible
    plan within the spring margin wins. A feasible plan that eats into the margin is returned only
    if no angle keeps it (extras spring_use says how close it is). If nothing is feasible: the
    refusal at the angle of least impulse, among those that clear the lip margin if any."""
    lo, hi = launcher.min_launch_angle_rad, launcher.max_launch_angle_rad
    n = max(2, round(math.degrees(hi - lo) / config.angle_step_deg) + 1)
    within = 1.0 - config.auto_spring_margin
    ranked: list[tuple[bool, bool, float, float]] = []  # (short of the lip margin, tight spring, sens, angle)
    for th in np.linspace(lo, hi, n):
        try:  # an angle whose coast cannot pass the lip crossing or reach the site: skip it
            ctx = context(float(th))
            v0 = ballistics.launch_speed(ctx.site.x_m, ctx.target_z, float(th), g)
        except InputError:
            continue
        clearance = ballistics.height_at(ctx.geometry.lip_distance_m, v0, float(th), g)
        clearance -= ctx.geometry.lip_height_m + ctx.radius
        sens = ballistics.arrival_time_sensitivity(ctx.target_z, v0, float(th), g)
        tight_spring = _spring_use(ctx, _compression(ctx, v0, float(th))) > within
        ranked.append((clearance < config.auto_min_lip_clearance_m, tight_spring, sens, float(th)))
    if not ranked:
        raise InputError("no launch angle reaches the site")
    ranked.sort()
    refusals: list[tuple[bool, float, float]] = []  # (short of the lip margin, impulse needed, angle)
    tight: LaunchSolution | None = None  # the best feasible plan that eats into the spring margin
    last: LaunchSolution | None = None  # the last plan actually computed
    unplannable: list[str] = []
    for short, _tight, _sens, th in ranked:
        try:
            ctx = context(th)
            if refusals:  # already refused once: check this angle's need first (cheap, same measure)
                need = _screen_need(ctx, th)
                if need > ctx.motor.total_impulse_ns:
                    refusals.append((short, need, th))
                    continue
            sol = _plan_at_angle(ctx, th, recommend=False)
        except InputError as exc:  # this angle cannot be planned (no convergence)
            unplannable.append(str(exc))
            continue
        last = sol
        if sol.feasible:
            sol = replace(sol, extras={**sol.extras, "angle_auto": 1.0})
            if sol.extras["spring_use"] <= within:
                return sol
            tight = tight or sol
        else:
            refusals.append((short, sol.impulse_required_ns, th))
    if tight is not None:
        return tight
    for _short, _need, th in sorted(refusals):  # re-plan with the full refusal text (recommendation)
        try:
            return _plan_at_angle(context(th), th)
        except InputError as exc:  # a screened angle that cannot be planned: the next one
            unplannable.append(str(exc))
    if last is not None:
        return last
    raise InputError(f"no launch angle gives a plan for this site: {unplannable[0]}")


def _screen_need(ctx: _Context, th: float) -> float:
    """impulse_needed as the plan at this angle would report it (impulse_required_ns): the finite
    model aims at the same burn-end rest point as _finite's first solve."""
    if ctx.config.model == "finite":
        ctx = replace(ctx, rest_height_m=ctx.config.stop_height_m)
    return impulse_needed(ctx, th)


# ---------------------------------------------------------------- one angle


def _plan_at_angle(ctx: _Context, theta: float, recommend: bool = True) -> LaunchSolution:
    if ctx.config.model == "finite":
        return _finite(ctx, theta, recommend)
    return _impulsive(ctx, theta, recommend)


def _spin_floor(ctx: _Context) -> float:
    return 2.0 * math.pi * ctx.config.min_turns_per_burn / ctx.motor.burn_time_s


def _pick_spin(ctx: _Context, phi: float) -> tuple[float, list[str]]:
    """Signed spin rate of least side impulse the wheels can give at cone angle phi."""
    cap = coning.spin_cap(ctx.launcher.wheel_max_speed_radps, ctx.launcher.wheel_radius_m, ctx.bot.radius_m, phi)
    lo = _spin_floor(ctx)
    problems: list[str] = []
    if lo > cap:
        w0, w1 = (abs(w) for w in coning.wheel_speeds(lo, phi, ctx.launcher.wheel_radius_m, ctx.bot.radius_m))
        problems.append(
            f"wheel servo limit: {ctx.config.min_turns_per_burn:g} turn(s) per {ctx.motor.burn_time_s:.2f} s burn "
            f"needs |omega| >= {lo:.2f} rad/s, wheels {w0:.2f}/{w1:.2f} rad/s > limit "
            f"{ctx.launcher.wheel_max_speed_radps:.2f} rad/s (max |omega| {cap:.2f} rad/s)"
        )
        return ctx.config.spin_direction * cap, problems
    if ctx.config.model == "paper":  # the paper's rule: the most whole turns the wheels allow
        turns = max(1, math.floor(cap * ctx.motor.burn_time_s / (2.0 * math.pi) + 1e-9))
        return ctx.config.spin_direction * 2.0 * math.pi * turns / ctx.motor.burn_time_s, problems
    w, _ratio = coning.best_spin_rate(ctx.motor, lo, cap)
    return ctx.config.spin_direction * w, problems


def _finite_residual(
    ctx: _Context, th: float, tables: BurnTables, spin: tuple[complex, complex] | None, sigma: int, v0: float, ti: float
) -> tuple[np.ndarray, _Burn]:
    """Miss (x, z) of the burn-end position for unknowns (v0, t_i); spin None = scale mode."""
    g, tb = ctx.g, tables.burn_time_s
    x, z, vx, vz = ballistics.state_at(ti, v0, th, g)
    qx, qz = -vx, g * tb - vz  # the in-plane delta-v the thrust must give
    qn = math.hypot(qx, qz)
    q_ang = math.atan2(qz, qx)
    if spin is None:
        s, a2 = tables.scale_for_delta_v(qn)
        beta, phi, side2, phase, omega = q_ang, 0.0, 0.0, 0.0, 0.0
    else:
        c_end, c2_end = spin
        cb = abs(c_end)
        ab = tables.a_end
        cos2 = (qn * qn - cb * cb) / (ab * ab - cb * cb)
        phi = math.acos(math.sqrt(min(1.0, max(0.0, cos2))))
        gamma = math.atan2(sigma * math.sin(phi) * cb, math.cos(phi) * ab)
        beta = q_ang - gamma
        rot = sigma * cb / c_end if cb > 0.0 else 1.0 + 0j  # exp(i alpha0)
        side2 = float((rot * c2_end).real)
        phase = math.atan2(rot.imag, rot.real)
        a2 = math.cos(phi) * tables.a2_end
        s, omega = 1.0, 0.0
    ca, sa = math.cos(beta), math.sin(beta)
    sp = math.sin(phi) * side2
    px = x + vx * tb + a2 * ca - sp * sa
    pz = z + vz * tb + a2 * sa + sp * ca - 0.5 * g * tb * tb
    miss = np.array([px - ctx.site.x_m, pz - ctx.aim_z])
    return miss, _Burn(v0, ti, beta, phi, phase, omega, s, sigma)


def _newton(
    f: Callable[[float, float], tuple[np.ndarray, _Burn]], v0: float, ti: float, tol: float, iters: int
) -> tuple[_Burn, float]:
    """Damped Newton in (v0, t_i) with a finite-difference Jacobian; returns (burn, |miss|)."""
    r, b = f(v0, ti)
    err = float(np.hypot(*r))
    for _ in range(iters):
        if err < tol:
            break
        h0, h1 = 1e-6 * max(1.0, v0), 1e-6 * max(1.0, ti)
        j = np.column_stack([(f(v0 + h0, ti)[0] - r) / h0, (f(v0, ti + h1)[0] - r) / h1])
        try:
            step = np.linalg.solve(j, -r)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(step)):
            break
        lam = 1.0
        for _ in range(20):
            nv, nt = v0 + lam * step[0], ti + lam * step[1]
            if nv > 0.0:
                r2, b2 = f(nv, nt)
                e2 = float(np.hypot(*r2))
                if e2 < err:
                    v0, ti, r, b, err = nv, nt, r2, b2, e2
                    break
            lam *= 0.5
        else:
            break
    return b, err


def _finite_burn(
    ctx: _Context, th: float, recommend: bool
) -> tuple[BurnTables, _Burn, float, float, list[str], bool, bool]:
    """(tables, burn, omega, impulse needed, problems, coned, lower bound) of the plan aimed at
    ctx.aim_z; lower bound: the need is at the burn tables' largest scale, so only a lower bound."""
    g = ctx.g
    tables = burn_tables(ctx.motor, ctx.bot.mass_kg)
    tb = tables.burn_time_s
    tol, iters = ctx.config.tolerance_m, ctx.config.max_iterations
    v_ball = ballistics.launch_speed(ctx.site.x_m, ctx.target_z, th, g)
    t_arr = ballistics.time_to_height(ctx.target_z, v_ball, th, g)
    # 1) the straight burn of a scaled motor: impulse needed, and the starting point
    burn_s, err = _newton(
        lambda v, t: _finite_residual(ctx, th, tables, None, 1, v, t), v_ball, max(0.0, t_arr - 0.6 * tb), tol, iters
    )
    need = burn_s.scale * ctx.motor.total_impulse_ns
    if err > 1e-4:
        raise InputError(f"finite-burn solve did not converge for this site (miss {err:.3g} m)")
    problems: list[str] = []
    best: _Burn | None = None
    omega = 0.0
    beyond = burn_s.scale >= tables.max_scale * (1.0 - 1e-9)  # at the tables' edge: a lower bound
    if burn_s.scale > 1.0:
        problems.append(_impulse_problem(ctx, th, need, recommend, lower_bound=beyond))
        best = replace(burn_s, scale=1.0)  # fly the real motor straight: the touchdown it would give
    else:
        # 2) spin rate for the expected cone angle, then aim with the residual phased in-plane
        phi_guess = math.acos(min(1.0, burn_s.scale))
        omega, spin_problems = _pick_spin(ctx, phi_guess)
        for _ in range(4):
            spin = tables.spin(omega)
            ends = (spin.c_end, spin.c2_end)
            sols = []
            for sigma in (1, -1):
                b, e = _newton(
                    lambda v, t, s=sigma, ends=ends: _finite_residual(ctx, th, tables, ends, s, v, t),  # type: ignore[misc]
                    burn_s.v0,
                    burn_s.t_ign,
                    tol,
                    iters,
                )
                if e < 1e-4:
                    sols.append((b.phi, -sigma, b))
            if not sols:
                problems.append(
                    f"cone angle: cannot throttle {ctx.motor.total_impulse_ns:.2f} N*s down to the "
                    f"{need:.2f} N*s this site needs within 90 deg of coning (site too shallow; limit "
                    f"{math.degrees(ctx.launcher.max_cone_angle_rad):.1f} deg)"
                )
                best = burn_s
                break
            chosen = min(sols, key=lambda s: (s[0], s[1]))[2]
            chosen.omega = omega
            best = chosen
            new_omega, spin_problems = _pick_spin(ctx, chosen.phi)
            if abs(new_omega - omega) < 1e-6:
                break
            omega = new_omega
        assert best is not None
        omega = best.omega
        problems.extend(spin_problems)
    assert best is not None
    return tables, best, omega, need, problems, burn_s.scale <= 1.0 and best is not burn_s, beyond


def _finite(ctx: _Context, th: float, recommend: bool) -> LaunchSolution:
    """Plan, then raise the rest height until the burn's path clears the floor (see module doc)."""
    c = replace(ctx, rest_height_m=ctx.config.stop_height_m)
    tables, best, omega, need, problems, coned, lower_bound = _finite_burn(c, th, recommend)
    if lower_bound:
        c = replace(c, impulse_lower_bound=True)
    if coned:
        spin = tables.spin(omega)
        ends = (spin.c_end, spin.c2_end)
        for _ in range(4):
            best, stroke_problem = _commanded_stroke(c, th, tables, best, omega)
            if stroke_problem:  # the plan stays the continuous-stroke one, refused by name
                problems = [*problems, stroke_problem]
                break
            pos = _trajectory(c, th, tables, best, omega)["pos"]
            dip = c.target_z + c.config.burn_floor_clearance_m - float(pos[:-1, 2].min())
            if dip <= 1e-6:
                break
            c = replace(c, rest_height_m=c.rest_height_m + dip)
            b, err = _newton(
                functools.partial(_finite_residual, c, th, tables, ends, best.sigma),
                best.v0,
                best.t_ign,
                c.config.tolerance_m,
                c.config.max_iterations,
            )
            if err > 1e-4:
                break
            b.omega = omega
            best = b
    return _assemble_finite(c, th, tables, best, omega, need, problems)


def _commanded_stroke(ctx: _Context, th: float, tables: BurnTables, b: _Burn, omega: float) -> tuple[_Burn, str]:
    """The burn re-aimed for the launch speed of the whole-microstep stepper target, and "" - or,
    when the stepper cannot command the stroke (it rounds to 0 microsteps, or a few microsteps
    cannot lift the bot), b unchanged and that launcher limit as a refusal reason.

    v0 is fixed by the rounded stroke; t_i is re-solved for the burn-end height (the x miss left,
    a few mm, is reported as burn_end_miss_m)."""
    la = ctx.launcher
    x = spring.compression_for_speed(b.v0, th, ctx.g, ctx.bot, la)
    steps = round(x * la.stepper_microsteps_per_m)
    x_cmd = steps / la.stepper_microsteps_per_m
    v_cmd = spring.speed_for_compression(x_cmd, th, ctx.g, ctx.bot, la)
    if steps <= 0 or v_cmd <= 0.0:  # v0 would be 0: no coast to plan (and divisions by v0)
        what = "rounds to 0 microsteps" if steps <= 0 else f"of {steps} microstep(s) cannot lift the bot"
        return b, (
            f"stepper resolution: stroke {what} (needs {x * 1e6:.2f} um, one step "
            f"{1e6 / la.stepper_microsteps_per_m:.2f} um) at launch angle {math.degrees(th):.1f} deg: site too close"
        )
    spin = tables.spin(omega)
    ends = (spin.c_end, spin.c2_end)

    def miss_z(ti: float) -> tuple[float, _Burn]:
        r, nb = _finite_residual(ctx, th, tables, ends, b.sigma, v_cmd, ti)
        return float(r[1]), nb

    ti = b.t_ign
    r, out = miss_z(ti)
    for _ in range(ctx.config.max_iterations):
        if abs(r) < ctx.config.tolerance_m:
            break
        h = 1e-6 * max(1.0, ti)
        slope = (miss_z(ti + h)[0] - r) / h
        if slope == 0.0 or not math.isfinite(slope):
            break
        ti -= r / slope
        r, out = miss_z(ti)
    out.omega = omega
    return (out if abs(r) < 1e-4 else b), ""


def _impulse_problem(ctx: _Context, th: float, need: float, recommend: bool, *, lower_bound: bool = False) -> str:
    """The impulse refusal. lower_bound: the need is past the largest scaled motor the burn
    tables model (up to burn.MAX_SCALE times this curve), so only "more than" is known."""
    have = ctx.motor.total_impulse_ns
    needed = f"{need:.2f} N*s"
    if lower_bound:
        needed = f"> {need:.2f} N*s (past the burn model's largest motor, {need / have:.3g}x this curve)"
    text = f"impulse needed {needed} > available {have:.2f} N*s (motor {ctx.motor.name})"
    if not recommend:  # a candidate angle during the auto search: keep it cheap
        return text
    depth = _deepest_floor(ctx.motor, ctx.g, ctx.geometry.lip_distance_m, th, ctx.bot, ctx.launcher, ctx.config)
    text += (
        f"; deepest reachable floor {depth:.1f} m (lip {ctx.geometry.lip_distance_m:g} m, {math.degrees(th):.1f} deg)"
    )
    if ctx.config.recommend_motor:
        bigger, unreadable = _recommend(ctx, th, need)
        text += f"; needs a motor of {'>' if lower_bound else '>='} {need:.1f} N*s class" + (
            f" such as {bigger}" if bigger else " (none in the motor library)"
        )
        text += "".join(f" ({note})" for note in unreadable)
    return text


@functools.lru_cache(maxsize=256)
def _deepest_floor(
    motor: Motor, g: float, lip_m: float, th: float, bot: BotParams, launcher: LauncherParams, config: SolverConfig
) -> float:
    """envelope.deepest_floor, memoised: it does not depend on the site, so a Monte Carlo of
    re-plans to one infeasible pit pays its root-find once, not per run."""
    from speer_launcher.flight_dynamics.envelope import deepest_floor  # envelope builds on the solver

    return deepest_floor(motor, g, lip_m, th, bot, launcher, config)


def impulse_needed(ctx: _Context, th: float, *, rocket: bool = False) -> float:
    """Total impulse of a motor with this curve shape (thrust and propellant scaled) that just
    reaches the site at this angle with no coning. rocket=True makes the paper model use the rocket
    equation as the paper's depth figure does."""
    g, m0 = ctx.g, ctx.bot.mass_kg
    v0 = ballistics.launch_speed(ctx.site.x_m, ctx.target_z, th, g)
    t_f = ballistics.time_to_height(ctx.target_z, v0, th, g)
    if ctx.config.model == "finite":
        tables = burn_tables(ctx.motor, m0)
        b, err = _newton(
            lambda v, t: _finite_residual(ctx, th, tables, None, 1, v, t),
            v0,
            max(0.0, t_f - 0.6 * tables.burn_time_s),
            ctx.config.tolerance_m,
            ctx.config.max_iterations,
        )
        if err > 1e-4:
            raise InputError(f"finite-burn solve did not converge for this site (miss {err:.3g} m)")
        return b.scale * ctx.motor.total_impulse_ns
    _x, _z, vx, vz = ballistics.state_at(t_f, v0, th, g)
    vf = math.hypot(vx, vz)
    if ctx.config.model == "paper" and not rocket:
        return m0 * vf
    c = ctx.motor.exhaust_velocity_mps
    return c * m0 * (1.0 - math.exp(-vf / c))


def _recommend(ctx: _Context, th: float, need: float) -> tuple[str | None, tuple[str, ...]]:
    """The smallest library motor that reaches this site at this angle (its own curve shape), and
    the library files that could not be read."""
    cfg = replace(
        ctx.config, recommend_motor=False, model="impulsive" if ctx.config.model == "paper" else ctx.config.model
    )
    motors, unreadable = _motor_library(ctx.config.motor_dir or str(default_motor_dir()))
    for m in motors:
        if m.total_impulse_ns < need or m.propellant_mass_kg >= ctx.bot.mass_kg:
            continue
        try:
            if impulse_needed(replace(ctx, motor=m, config=cfg), th) <= m.total_impulse_ns:
                return m.name, unreadable
        except InputError:
            continue
    return None, unreadable


def _motor_library(motor_dir: str) -> tuple[tuple[Motor, ...], tuple[str, ...]]:
    """(motors, unreadable) of motor_dir, parsed once per set of files (name, size, mtime);
    unreadable says which .eng files were skipped and why ("SPEER_X.eng unreadable: line 3: ...")."""
    try:
        files = tuple((p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(Path(motor_dir).glob("*.eng")))
    except OSError as exc:  # the directory changed under the scan
        return (), (f"motor library {motor_dir} unreadable: {exc}",)
    return _parsed_library(motor_dir, files)


@functools.lru_cache(maxsize=8)
def _parsed_library(
    motor_dir: str, files: tuple[tuple[str, int, int], ...]
) -> tuple[tuple[Motor, ...], tuple[str, ...]]:
    motors: list[Motor] = []
    unreadable: list[str] = []
    for name, _size, _mtime in files:
        path = Path(motor_dir) / name
        try:
            motors.append(read_eng(path))
        except InputError as exc:
            why = str(exc).removeprefix(f"{path}:").strip()
            why = re.sub(r"^(\d+): ", r"line \1: ", why)
            unreadable.append(f"{name} unreadable: {why}")
    return tuple(sorted(motors, key=lambda m: m.total_impulse_ns)), tuple(unreadable)


def _trajectory(ctx: _Context, th: float, tables: BurnTables, b: _Burn, omega: float) -> dict[str, np.ndarray]:
    """Coast samples then burn samples of the plan in the solver's model (3-D: x, y, z)."""
    g = ctx.g
    tc = np.linspace(0.0, max(b.t_ign, 0.0), 200)
    c, s = math.cos(th), math.sin(th)
    coast = np.column_stack([b.v0 * c * tc, 0 * tc, b.v0 * s * tc - 0.5 * g * tc * tc])
    x, z, vx, vz = ballistics.state_at(b.t_ign, b.v0, th, g)
    tau = tables.t
    a3, p3, q3 = coning.axis_vectors(b.beta)
    ka = math.cos(b.phi) * b.scale  # scale mode (infeasible report): mass effect neglected
    sphi = math.sin(b.phi)
    if omega != 0.0 and sphi > 0.0:
        rot = complex(math.cos(b.phase), math.sin(b.phase))
        spin = tables.spin(omega)
        sv, sr = rot * spin.c, rot * spin.c2
    else:
        sv = sr = np.zeros_like(tau, dtype=complex)
    r0 = np.array([x, 0.0, z])
    v0 = np.array([vx, 0.0, vz])
    grav = np.array([0.0, 0.0, -g])
    vel = v0 + grav * tau[:, None] + ka * tables.a[:, None] * a3
    vel = vel + sphi * (sv.real[:, None] * p3 + sv.imag[:, None] * q3)
    pos = r0 + v0 * tau[:, None] + 0.5 * grav * (tau * tau)[:, None] + ka * tables.a2[:, None] * a3
    pos = pos + sphi * (sr.real[:, None] * p3 + sr.imag[:, None] * q3)
    return {"coast": coast, "pos": pos, "vel": vel, "tau": tau}


def _assemble_finite(
    ctx: _Context, th: float, tables: BurnTables, b: _Burn, omega: float, need: float, problems: list[str]
) -> LaunchSolution:
    g = ctx.g
    traj = _trajectory(ctx, th, tables, b, omega)
    pos, vel = traj["pos"], traj["vel"]
    below = np.nonzero(pos[:, 2] <= ctx.target_z + 1e-9)[0]
    if below.size and below[0] > 0:
        k = int(below[0])
        z0, z1 = pos[k - 1, 2], pos[k, 2]
        w = 0.0 if z0 == z1 else (z0 - ctx.target_z) / (z0 - z1)
        v_td = vel[k - 1] + w * (vel[k] - vel[k - 1])
        touchdown = float(np.linalg.norm(v_td))
    else:
        v_end = vel[-1]
        drop = max(0.0, pos[-1, 2] - ctx.target_z)
        touchdown = float(math.sqrt(float(np.dot(v_end, v_end)) + 2.0 * g * drop))
    all_xz = np.vstack([traj["coast"][:, [0, 2]], pos[:, [0, 2]]])
    sol = _common(ctx, th, b.v0, b.t_ign, b.beta, b.phi, b.phase, omega, need, touchdown, all_xz)
    side = coning.side_impulse_ratio(ctx.motor, omega) if omega else 0.0
    extras = dict(sol.extras)
    extras.update(
        side_velocity_mps=float(math.sin(b.phi) * abs(tables.spin(omega).c_end)) if omega else 0.0,
        lateral_offset_m=float(pos[-1, 1]),
        burn_end_miss_m=float(math.hypot(pos[-1, 0] - ctx.site.x_m, pos[-1, 2] - ctx.aim_z)),
        rest_height_m=ctx.rest_height_m,
        stop_height_m=ctx.config.stop_height_m,
    )
    if ctx.impulse_lower_bound:  # impulse_required_ns is only a lower bound (see the reason)
        extras["impulse_required_lower_bound"] = 1.0
    sol = replace(sol, side_impulse_ratio=float(side), extras=extras)
    reasons = problems + _limit_problems(ctx, sol)
    return replace(sol, feasible=not reasons, reason="; ".join(reasons))


def _impulsive(ctx: _Context, th: float, recommend: bool) -> LaunchSolution:
    g, m0 = ctx.g, ctx.bot.mass_kg
    v0 = ballistics.launch_speed(ctx.site.x_m, ctx.target_z, th, g)
    t_f = ballistics.time_to_height(ctx.target_z, v0, th, g)
    _x, _z, vx, vz = ballistics.state_at(t_f, v0, th, g)
    vf = math.hypot(vx, vz)
    motor = ctx.motor
    c = motor.exhaust_velocity_mps
    dv_max = c * math.log(m0 / (m0 - motor.propellant_mass_kg))
    if ctx.config.model == "paper":
        need = m0 * vf  # the paper's J_net = m v_f
        cos_phi = need / motor.total_impulse_ns
    else:
        need = c * m0 * (1.0 - math.exp(-vf / c))  # rocket equation for a scaled motor
        cos_phi = vf / dv_max
    problems: list[str] = []
    if cos_phi > 1.0:
        problems.append(_impulse_problem(ctx, th, need, recommend))
        phi = 0.0
    else:
        phi = math.acos(cos_phi)
    omega, spin_problems = _pick_spin(ctx, phi)
    problems.extend(spin_problems)
    s_int = coning.side_integral(motor, omega)[0]
    phase = -math.atan2(s_int.imag, s_int.real)  # residual in-plane, along +p
    beta = math.atan2(-vz, -vx)
    tc = np.linspace(0.0, t_f, 400)
    xz = np.column_stack([v0 * math.cos(th) * tc, v0 * math.sin(th) * tc - 0.5 * g * tc * tc])
    # the idealised impulse at contact nulls the velocity by construction: this model has no
    # touchdown prediction of its own (NaN; JSON null), unlike `finite`
    sol = _common(ctx, th, v0, t_f, beta, phi, phase, omega, need, math.nan, xz)
    extras = dict(sol.extras)
    extras["delta_v_available_mps"] = dv_max
    reasons = problems + _limit_problems(ctx, sol)
    return replace(
        sol,
        feasible=not reasons,
        reason="; ".join(reasons),
        side_impulse_ratio=float(coning.side_impulse_ratio(motor, omega)),
        extras=extras,
    )


def _common(
    ctx: _Context,
    th: float,
    v0: float,
    t_ign: float,
    beta: float,
    phi: float,
    phase: float,
    omega: float,
    need: float,
    touchdown: float,
    xz: np.ndarray,
) -> LaunchSolution:
    """Fields every model shares: spring, coast, clearances, wheels."""
    g = ctx.g
    x_spring = _compression(ctx, v0, th)
    t_coast = ballistics.time_to_height(ctx.target_z, v0, th, g)
    _x, _z, vx, vz = ballistics.state_at(t_coast, v0, th, g)
    d = ctx.geometry.lip_distance_m
    lip = ballistics.height_at(d, v0, th, g) - ctx.geometry.lip_height_m - ctx.radius
    far = _far_wall_clearance(ctx, xz)
    w0, w1 = coning.wheel_speeds(omega, phi, ctx.launcher.wheel_radius_m, ctx.bot.radius_m)
    return LaunchSolution(
        feasible=True,
        reason="",
        model=ctx.config.model,
        motor=ctx.motor.name,
        gravity_mps2=g,
        bot_mass_kg=ctx.bot.mass_kg,
        site_x_m=ctx.site.x_m,
        site_z_m=ctx.site.z_m,
        launch_angle_rad=th,
        launch_speed_mps=v0,
        spring_compression_m=x_spring,
        stepper_target_microsteps=round(x_spring * ctx.launcher.stepper_microsteps_per_m),
        coast_time_s=t_coast,
        impact_velocity_mps=(vx, vz),
        impact_speed_mps=math.hypot(vx, vz),
        thrust_axis_rad=beta,
        cone_angle_rad=phi,
        spin_rate_radps=omega,
        cone_phase_rad=math.remainder(phase, 2.0 * math.pi),
        wheel_speeds_radps=(w0, w1),
        ignition_time_s=t_ign,
        burn_time_s=ctx.motor.burn_time_s,
        predicted_touchdown_speed_mps=touchdown,
        lip_clearance_m=lip,
        impulse_required_ns=need,
        impulse_available_ns=ctx.motor.total_impulse_ns,
        extras={
            "far_wall_clearance_m": far,
            "spring_force_n": ctx.launcher.spring_constant_npm * x_spring,
            "spring_use": _spring_use(ctx, x_spring),
        },
    )


def _far_wall_clearance(ctx: _Context, xz: np.ndarray) -> float:
    """Least horizontal gap between the bot's surface and the far wall (rim above the lip height,
    the wall under the overhang below it)."""
    geo = ctx.geometry
    wall = np.where(
        xz[:, 1] >= geo.lip_height_m - ctx.radius, geo.far_wall_distance_m, geo.far_wall_distance_m + geo.overhang_m
    )
    return float(np.min(wall - ctx.radius - xz[:, 0]))


def _limit_problems(ctx: _Context, sol: LaunchSolution) -> list[str]:
    out: list[str] = []
    la, cfg = ctx.launcher, ctx.config
    if ctx.site.x_m <= ctx.geometry.lip_distance_m:
        out.append(
            f"lip collision: site x {ctx.site.x_m:.2f} m is short of the lip at {ctx.geometry.lip_distance_m:.2f} m"
        )
    elif sol.lip_clearance_m < cfg.min_lip_clearance_m - 1e-9:
        out.append(
            f"lip collision: clearance {sol.lip_clearance_m:.3f} m < required {cfg.min_lip_clearance_m:.3f} m "
            f"at lip distance {ctx.geometry.lip_distance_m:.2f} m"
        )
    far = sol.extras.get("far_wall_clearance_m", 1.0)
    if far < 0.0:
        out.append(
            f"far-wall collision: trajectory reaches {-far:.2f} m into the far wall/overhang "
            f"(rim at {ctx.geometry.far_wall_distance_m:.2f} m, overhang {ctx.geometry.overhang_m:.2f} m)"
        )
    if sol.spring_compression_m > la.max_compression_m:
        out.append(
            f"spring travel: compression {sol.spring_compression_m * 100:.2f} cm "
            f"> limit {la.max_compression_m * 100:.2f} cm"
        )
    force = la.spring_constant_npm * sol.spring_compression_m
    if force > la.max_spring_force_n:
        out.append(f"spring force limit: {force:.1f} N > stepper/cable limit {la.max_spring_force_n:.1f} N")
    if sol.cone_angle_rad > la.max_cone_angle_rad + 1e-12:
        out.append(
            f"cone angle {math.degrees(sol.cone_angle_rad):.1f} deg "
            f"> limit {math.degrees(la.max_cone_angle_rad):.1f} deg "
            f"(site too shallow: needs {sol.impulse_required_ns:.2f} of {sol.impulse_available_ns:.2f} N*s)"
        )
    if sol.predicted_touchdown_speed_mps > cfg.max_touchdown_speed_mps:
        out.append(
            f"touchdown speed {sol.predicted_touchdown_speed_mps:.2f} m/s "
            f"> limit {cfg.max_touchdown_speed_mps:.2f} m/s (side impulse at cone angle "
            f"{math.degrees(sol.cone_angle_rad):.1f} deg, ratio {sol.side_impulse_ratio:.3f}; "
            f"rest height {sol.extras.get('rest_height_m', 0.0) * 100:.1f} cm)"
        )
    if sol.ignition_time_s < 0.0:
        out.append(
            f"ignition {-sol.ignition_time_s:.2f} s before launch: "
            f"site too shallow for a {ctx.motor.burn_time_s:.2f} s burn"
        )
    return out
