"""The automatic launch angle: the least arrival-time sensitivity to v0 among angles that clear the
lip with margin and leave a share of the spring unused (DESIGN "Sensitivity"), or, when nothing is
feasible, the refusal at the angle of least impulse."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from speer_common.plan import InputError, LauncherParams, LaunchSolution
from speer_launcher.flight_dynamics import assembly, ballistics
from speer_launcher.flight_dynamics.config import SolverConfig
from speer_launcher.flight_dynamics.context import PlanContext
from speer_launcher.flight_dynamics.refusals import impulse_needed


def screen_need(ctx: PlanContext, th: float) -> float:
    """impulse_needed as the plan at this angle would report it (impulse_required_ns): the finite
    model aims at the same burn-end rest point as finite_burn.plan_burn's first solve."""
    if ctx.config.model == "finite":
        ctx = replace(ctx, rest_height_m=ctx.config.stop_height_m)
    return impulse_needed(ctx, th)


def auto(
    context: Callable[[float], PlanContext], launcher: LauncherParams, config: SolverConfig, g: float
) -> LaunchSolution:
    """Least arrival-time sensitivity to v0 among angles that clear the lip with margin and leave
    config.auto_spring_margin of the spring's travel and force unused. context(th): the plan
    context at angle th (the site may depend on it: the paper's lip-and-depth case).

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
        tight_spring = ctx.spring_use(ctx.compression(v0, float(th))) > within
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
                need = screen_need(ctx, th)
                if need > ctx.motor.total_impulse_ns:
                    refusals.append((short, need, th))
                    continue
            sol = assembly.plan_at_angle(ctx, th, recommend=False)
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
            return assembly.plan_at_angle(context(th), th)
        except InputError as exc:  # a screened angle that cannot be planned: the next one
            unplannable.append(str(exc))
    if last is not None:
        return last
    raise InputError(f"no launch angle gives a plan for this site: {unplannable[0]}")
