"""Stop height from the error budget: plan the burn to end a margin above the floor, not at it.

A plan that brings the bot to rest exactly at floor contact is a knife edge: a burn that ends 10 cm
low hits the floor still decelerating at ~T/m (sqrt(2 a dz), over 1 m/s), one that ends 10 cm high
only adds a free fall (sqrt(2 g dz), 0.6 m/s on the Moon). So the burn-end height is raised by the
remaining 1-sigma height error times a confidence:
- timing: an ignition dt late moves the burn's end down by (g t_b - v_z(t_i)) dt (the descent over
  the burn plus gravity's share), so sigma_z = |v_z(t_i) - g t_b| * timing_sigma_s, with the timing
  sigma what is left after the closed loop (bot clock, exit-speed measurement through the retime);
- site height from the rangefinder: z = r sin(el), sigma_z^2 = (sin(el) sigma_r)^2 + (r cos(el) sigma_el)^2;
  a site chosen from a map (out of sight) adds the map's height 1-sigma (site_height_sigma_m).
- the motor (config/motor_lot.yaml's scatter, 1 sigma): a burn stretched by eps_b with the same
  impulse spends longer descending, the burn's end drops by eps_b x the burn's descent
  (~ |v_z(t_i)| t_b / 2); an impulse short by eps_I leaves eps_I x the burn's delta-v unremoved and
  ends eps_I dv t_b / 2 lower; the igniter's delay spread adds to the timing sigma (its mean is fired
  early by the bot).
- the drag (a plan in air): the force's scale is known to drag_rel (Cd and density, air.py); an
  error eps moves the burn's end by eps x the drag's own shift of it (extras drag_shift_z_m, and
  drag_shift_vz_mps of its vertical speed). A vacuum plan has no shift, and this term is zero.
stop = confidence * sqrt(sum of squares); the solver's own stop_height_m stays a floor under it.

The height sigma treats every error as symmetric; the landing is not. A burn that ends low hits the
floor still decelerating, one that ends high adds a free fall; too little impulse arrives with the
unremoved speed, too much stops high and falls. robust_stop() scans the stop height with this
module's own burn-end model (not the simulator's: a point mass whose burn errors shift its end
state linearly, over a fixed seeded set of error draws) and picks the height that lands the most
(<= 2 m/s), ties to the softest; it says what it expects (landed, soft fraction, touchdown p95).
The solver then reports the stop height (extras stop_height_m) with its predicted touchdown speed.
The touchdown refusal limit applies to the residual on top of the deliberate free fall:
hypot(max_touchdown_speed_mps, sqrt(2 g stop)), so a margin never refuses its own plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from speer_common.motor import Motor
from speer_common.motor_lot import MotorLot
from speer_common.plan import (
    BotParams,
    InputError,
    LauncherParams,
    LaunchSite,
    LaunchSolution,
    PitGeometry,
    require_finite,
)
from speer_launcher.flight_dynamics.air import Air
from speer_launcher.flight_dynamics.solver import SolverConfig, solve


@dataclass(frozen=True)
class ErrorBudget:
    """1-sigma errors left at the burn (s, m, rad) and the confidence in sigmas."""

    timing_sigma_s: float = 0.0
    range_sigma_m: float = 0.1
    elevation_sigma_rad: float = math.radians(0.2)
    confidence_sigma: float = 1.5
    site_height_sigma_m: float = 0.0  # a site from a map: its height's 1-sigma (0: ranged)
    # the motor lot (relative, 1 sigma) and the igniter's delay spread (s); zero: a perfect motor
    impulse_rel: float = 0.0
    burn_time_rel: float = 0.0
    impulse_burn_time_corr: float = 0.0
    igniter_delay_sigma_s: float = 0.0
    drag_rel: float = 0.0  # the drag force's 1 sigma (relative; Air.drag_sigma_rel); zero: vacuum or known

    def __post_init__(self) -> None:
        for name in ("timing_sigma_s", "range_sigma_m", "elevation_sigma_rad", "confidence_sigma",
                     "site_height_sigma_m", "impulse_rel",
                     "burn_time_rel", "igniter_delay_sigma_s", "drag_rel"):
            require_finite(f"error budget {name}", getattr(self, name), non_negative=True)
        require_finite("error budget impulse_burn_time_corr", self.impulse_burn_time_corr)
        if abs(self.impulse_burn_time_corr) > 1.0:
            raise InputError(f"error budget impulse_burn_time_corr {self.impulse_burn_time_corr} outside [-1, 1]")

    def with_lot(self, lot: MotorLot) -> ErrorBudget:
        """This budget with a motor lot's scatter and igniter spread."""
        return replace(self, impulse_rel=lot.impulse_rel, burn_time_rel=lot.burn_time_rel,
                       impulse_burn_time_corr=lot.impulse_burn_time_corr,
                       igniter_delay_sigma_s=lot.igniter_delay_sigma_s)

    def with_air(self, air: Air) -> ErrorBudget:
        """This budget with the drag's uncertainty in this air (zero in vacuum)."""
        return replace(self, drag_rel=air.drag_sigma_rel)


@dataclass(frozen=True)
class BurnSensitivity:
    """How the burn's end moves with each error, from the plan alone (vertical, m and m/s)."""

    dz_dt_mps: float  # burn-end height per second of late ignition
    descent_m: float  # the burn's own descent: a burn stretched by eps ends eps x this lower
    delta_v_mps: float  # what the burn removes: eps_I short leaves eps_I x this
    decel_mps2: float  # net deceleration during the burn (an early contact's speed)
    site_sigma_m: float  # the floor's height error: the rangefinder's, and a map's for a site out of sight
    drag_dz_m: float = 0.0  # the drag's shift of the burn-end height (a drag eps stronger: eps x this higher)
    drag_dvz_mps: float = 0.0  # and of its vertical speed (up positive)


def sensitivity(plan: LaunchSolution, budget: ErrorBudget) -> BurnSensitivity:
    g = plan.gravity_mps2
    vz_ign = plan.launch_speed_mps * math.sin(plan.launch_angle_rad) - g * plan.ignition_time_s
    tb = plan.burn_time_s
    r = math.hypot(plan.site_x_m, plan.site_z_m)
    el = math.atan2(plan.site_z_m, plan.site_x_m)
    s_site = math.hypot(math.sin(el) * budget.range_sigma_m, r * math.cos(el) * budget.elevation_sigma_rad,
                        budget.site_height_sigma_m)
    dv = abs(vz_ign) + g * tb  # the vertical speed at ignition and gravity's share over the burn
    return BurnSensitivity(abs(vz_ign - g * tb), 0.5 * abs(vz_ign) * tb, dv, dv / tb - g if tb > 0 else 0.0, s_site,
                           float(plan.extras.get("drag_shift_z_m", 0.0)),
                           float(plan.extras.get("drag_shift_vz_mps", 0.0)))


def height_sigma_m(plan: LaunchSolution, budget: ErrorBudget) -> float:
    """1-sigma error of the burn-end height above the floor for this plan (m)."""
    s = sensitivity(plan, budget)
    timing = s.dz_dt_mps * math.hypot(budget.timing_sigma_s, budget.igniter_delay_sigma_s)
    stretch = s.descent_m * budget.burn_time_rel
    short = 0.5 * s.delta_v_mps * plan.burn_time_s * budget.impulse_rel
    drag = s.drag_dz_m * budget.drag_rel
    return math.sqrt(timing**2 + s.site_sigma_m**2 + stretch**2 + short**2 + drag**2)


ROBUST_DRAWS = 4000  # fixed seeded error draws: the same plan always gets the same stop height
ROBUST_SEED = 17
ROBUST_MAX_STOP_M = 4.0
ROBUST_STEP_M = 0.01
LANDED_MPS = 2.0
SOFT_MPS = 1.0


@dataclass(frozen=True)
class RobustStop:
    stop_height_m: float
    predicted_landed_fraction: float
    predicted_soft_fraction: float
    predicted_touchdown_p95_mps: float
    heights_m: tuple[float, ...]  # the trade curve scanned
    landed: tuple[float, ...]
    soft: tuple[float, ...]


def touchdown_speeds(
    plan: LaunchSolution, budget: ErrorBudget, stop_m: float, z: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Touchdown speed (m/s) per error draw z (K, 5 standard normals: burn rate, impulse, timing,
    igniter, site) for the burn planned to end stop_m above the floor (this module's model)."""
    s = sensitivity(plan, budget)
    g = plan.gravity_mps2
    rho = budget.impulse_burn_time_corr
    e_b = budget.burn_time_rel * z[:, 0]
    e_i = budget.impulse_rel * (rho * z[:, 0] + math.sqrt(max(0.0, 1.0 - rho * rho)) * z[:, 1])
    dt = budget.timing_sigma_s * z[:, 2] + budget.igniter_delay_sigma_s * z[:, 3]
    # end height: late ignition and a stretched burn lower it, a short impulse lowers it by its
    # unremoved speed over half the burn, a floor measured too high raises the real gap
    h_end = stop_m - s.dz_dt_mps * dt - s.descent_m * e_b + 0.5 * s.delta_v_mps * plan.burn_time_s * e_i \
        + s.site_sigma_m * z[:, 4]
    u = -e_i * s.delta_v_mps  # vertical speed at burn end, down positive (short impulse: still falling)
    if budget.drag_rel > 0.0 and (s.drag_dz_m or s.drag_dvz_mps):  # a drag eps stronger: higher, rising
        e_d = budget.drag_rel * _drag_draws(z.shape[0])
        h_end = h_end + e_d * s.drag_dz_m
        u = u - e_d * s.drag_dvz_mps
    falling = np.sqrt(u * u + 2.0 * g * np.maximum(h_end, 0.0))
    in_burn = np.sqrt(u * u + 2.0 * max(s.decel_mps2, 0.0) * np.maximum(-h_end, 0.0))
    return np.where(h_end >= 0.0, falling, in_burn)


def _drag_draws(k: int) -> NDArray[np.float64]:
    """The drag's standard normals: their own seeded stream, so a vacuum plan's draws are unchanged."""
    return np.random.default_rng(ROBUST_SEED + 1).standard_normal(k)


def _draws() -> NDArray[np.float64]:
    return np.random.default_rng(ROBUST_SEED).standard_normal((ROBUST_DRAWS, 5))


def predict(plan: LaunchSolution, budget: ErrorBudget, stop_m: float) -> tuple[float, float, float]:
    """(landed fraction, soft fraction, touchdown p95 m/s) this model expects at stop_m."""
    v = touchdown_speeds(plan, budget, stop_m, _draws())
    return float(np.mean(v <= LANDED_MPS)), float(np.mean(v < SOFT_MPS)), float(np.percentile(v, 95))


def robust_stop(plan: LaunchSolution, budget: ErrorBudget) -> RobustStop:
    """The stop height that maximises the landed fraction for this error model (ties: the soft one)."""
    z = _draws()
    hs = np.round(np.arange(0.0, ROBUST_MAX_STOP_M + 1e-9, ROBUST_STEP_M), 6)
    landed, soft = [], []
    for h in hs:
        v = touchdown_speeds(plan, budget, float(h), z)
        landed.append(float(np.mean(v <= LANDED_MPS)))
        soft.append(float(np.mean(v < SOFT_MPS)))
    la, so = np.array(landed), np.array(soft)
    best = la.max()
    k = int(np.argmax(np.where(la >= best - 1.0 / ROBUST_DRAWS, so, -1.0)))
    v = touchdown_speeds(plan, budget, float(hs[k]), z)
    return RobustStop(float(hs[k]), float(la[k]), float(so[k]), float(np.percentile(v, 95)), tuple(hs.tolist()),
                      tuple(landed), tuple(soft))


def stop_height_m(plan: LaunchSolution, budget: ErrorBudget) -> float:
    return budget.confidence_sigma * height_sigma_m(plan, budget)


def config_with_margin(plan: LaunchSolution, budget: ErrorBudget, config: SolverConfig,
                       robust: bool = False) -> SolverConfig:
    """The solver options that fly `plan`'s site with the budget's stop height (robust: the one
    robust_stop picks; never below the configured one), the touchdown limit taken on top of the
    deliberate free fall."""
    h_budget = robust_stop(plan, budget).stop_height_m if robust else stop_height_m(plan, budget)
    h = max(config.stop_height_m, h_budget)
    limit = math.hypot(config.max_touchdown_speed_mps, math.sqrt(2.0 * plan.gravity_mps2 * h))
    return replace(config, stop_height_m=h, max_touchdown_speed_mps=max(config.max_touchdown_speed_mps, limit))


def solve_with_margin(
    site: LaunchSite,
    geometry: PitGeometry,
    motor: Motor,
    *,
    budget: ErrorBudget,
    gravity_mps2: float,
    angle_rad: float | None = None,
    bot: BotParams | None = None,
    launcher: LauncherParams | None = None,
    config: SolverConfig | None = None,
    robust: bool = False,
    air: Air | None = None,
) -> LaunchSolution:
    """The plan with the error budget's stop margin, as the solver node and the site selector's
    screen both ask it: solve() once for the descent the margin depends on, then again with the
    margin at that plan's angle (the same axis, the burn ending higher). Where the margin makes that
    angle infeasible and the angle was the solver's to choose (angle_rad None), the margined plan
    is searched at every angle once more (a lower angle can afford the higher stop). Other models,
    refusals and a margin under the configured stop height come back from the first solve.
    robust: the stop height robust_stop picks, and the plan says what it expects (extras
    predicted_landed_fraction, predicted_soft_fraction, predicted_touchdown_p95_mps)."""
    cfg = config if config is not None else SolverConfig()

    def fly(c: SolverConfig, angle: float | None) -> LaunchSolution:
        return solve(site, geometry, motor, gravity_mps2=gravity_mps2, angle_rad=angle, bot=bot, launcher=launcher,
                     config=c, air=air)

    first = fly(cfg, angle_rad)
    if cfg.model != "finite" or not first.feasible:
        return first
    margined = config_with_margin(first, budget, cfg, robust=robust)
    if margined.stop_height_m <= cfg.stop_height_m:
        return first
    sol = fly(margined, first.launch_angle_rad)
    if not sol.feasible and angle_rad is None:
        searched = fly(margined, None)
        sol = searched if searched.feasible else sol
    elif "angle_auto" in first.extras:  # the angle is still the one the auto angle chose
        sol = replace(sol, extras={**sol.extras, "angle_auto": first.extras["angle_auto"]})
    extras = {**sol.extras, "stop_height_sigma_m": height_sigma_m(first, budget),
              "stop_height_confidence_sigma": budget.confidence_sigma}
    if robust and math.isfinite(sol.ignition_time_s):
        landed, soft, p95 = predict(sol, budget, float(sol.extras.get("stop_height_m", 0.0)))
        extras.update(predicted_landed_fraction=landed, predicted_soft_fraction=soft,
                      predicted_touchdown_p95_mps=p95)
    return replace(sol, extras=extras)
