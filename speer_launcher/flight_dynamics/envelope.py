"""Deepest reachable floor for a motor: the impulse limit of the paper's Fig. "depth".

The floor depth h at which the impulse needed (solver.impulse_needed, same model as the plan)
equals the motor's total impulse, for a lip at distance d crossed as in solver.solve_lip_depth.
The `paper` model follows the paper's figure: rocket equation on its 20 N*s / 24.93 g motor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.optimize import brentq, minimize_scalar

from speer_common.motor import Motor
from speer_common.plan import (
    BotParams,
    InputError,
    LauncherParams,
    LaunchSite,
    PitGeometry,
    require_finite,
)
from speer_launcher.flight_dynamics import ballistics
from speer_launcher.flight_dynamics import solver as _solver

MAX_SEARCH_DEPTH_M = 5000.0


@dataclass(frozen=True)
class Envelope:
    max_depth_m: float
    motor: str
    model: str
    impulse_available_ns: float
    gravity_mps2: float
    lip_distance_m: float
    launch_angle_rad: float


def deepest_floor(
    motor: Motor,
    g: float,
    lip_distance_m: float,
    theta_rad: float,
    bot: BotParams,
    launcher: LauncherParams,
    config: _solver.SolverConfig,
) -> float:
    """Depth (m) where the needed impulse meets the (already modelled) motor's impulse."""
    radius = 0.0 if config.model == "paper" else bot.radius_m
    crossing = 0.0 if config.model == "paper" else radius + config.lip_crossing_margin_m
    have = motor.total_impulse_ns

    def excess(h: float) -> float:
        _v0, x = ballistics.lip_crossing_site(lip_distance_m, crossing, -h + radius, theta_rad, g)
        geo = PitGeometry(lip_distance_m=lip_distance_m, floor_depth_m=h, far_wall_distance_m=x + lip_distance_m + 1.0)
        ctx = _solver._Context(LaunchSite(x, -h), geo, motor, g, bot, launcher, config)
        return _solver.impulse_needed(ctx, theta_rad, rocket=True) - have

    lo, hi = max(0.05, 2.0 * radius + 0.01), MAX_SEARCH_DEPTH_M
    if excess(lo) > 0.0:
        return 0.0
    if excess(hi) < 0.0:
        return hi
    return float(brentq(excess, lo, hi, xtol=1e-4))


def max_depth(
    motor: Motor,
    *,
    gravity_mps2: float,
    lip_distance_m: float = 5.0,
    angle_rad: float | None = math.pi / 4,
    bot: BotParams | None = None,
    launcher: LauncherParams | None = None,
    config: _solver.SolverConfig | None = None,
) -> Envelope:
    """Deepest floor a bot with this motor can soft-land on; angle None = the best angle."""
    bot = bot or BotParams()
    launcher = launcher or LauncherParams()
    config = config or _solver.SolverConfig()
    g = _solver._check_inputs(gravity_mps2, bot, launcher, motor)
    d = require_finite("lip_distance_m", lip_distance_m, positive=True)
    modelled = _solver._paper_motor(motor, config) if config.model == "paper" else motor

    def depth(th: float) -> float:
        return deepest_floor(modelled, g, d, th, bot, launcher, config)

    if angle_rad is None:
        lo, hi = launcher.min_launch_angle_rad, launcher.max_launch_angle_rad
        res = minimize_scalar(lambda th: -depth(th), bounds=(lo, hi), method="bounded", options={"xatol": 1e-3})
        th = float(res.x)
    else:
        th = require_finite("launch angle", angle_rad)
        if not 0.0 < th < math.pi / 2:
            raise InputError(f"launch angle must be within (0, 90) deg, got {math.degrees(th):.2f}")
    return Envelope(depth(th), modelled.name, config.model, modelled.total_impulse_ns, g, d, th)
