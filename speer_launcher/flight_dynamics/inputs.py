"""Validation of the solver's inputs beyond what the dataclasses check when built (plan.py): gravity,
the bot against its motor, the launch angle against the launcher, the site against the pit."""

from __future__ import annotations

import math

from speer_common.motor import Motor
from speer_common.plan import BotParams, InputError, LauncherParams, LaunchSite, PitGeometry
from speer_common.validation import FieldError, number

DEFAULT_PIT_WIDTH_M = 65.0  # far wall this far past the lip when none is given (Marius Hills hole, Haruyama 2009)
MAX_GRAVITY_MPS2 = 100.0  # 10 g: no body SPEER could fly on; beyond it the arithmetic overflows
MAX_DISTANCE_M = 1.0e9  # sites, lips and depths beyond this are not pits (and overflow the coast maths)


def check_inputs(g: float, bot: BotParams, launcher: LauncherParams, motor: Motor) -> float:
    """Gravity, and the bot against its motor. BotParams and LauncherParams validate their own
    fields when built (plan.py), so a launcher here is already a possible one."""
    g = number("gravity_mps2", g, positive=True)
    if g > MAX_GRAVITY_MPS2:
        raise FieldError("gravity_mps2", f"must be <= {MAX_GRAVITY_MPS2:g} m/s^2, got {g}")
    if not isinstance(bot, BotParams) or not isinstance(launcher, LauncherParams):
        raise InputError("bot must be a BotParams and launcher a LauncherParams")
    if bot.mass_kg <= motor.propellant_mass_kg:
        raise FieldError(
            "bot.mass_kg", f"{bot.mass_kg} must exceed the motor's propellant {motor.propellant_mass_kg} kg"
        )
    return g


def check_angle(angle_rad: float, launcher: LauncherParams) -> float:
    """The launch angle as a float within the launcher's elevation range."""
    th = number("launch angle", angle_rad)
    if not launcher.min_launch_angle_rad - 1e-12 <= th <= launcher.max_launch_angle_rad + 1e-12:
        raise InputError(
            f"launch angle {math.degrees(th):.2f} deg outside the launcher's "
            f"{math.degrees(launcher.min_launch_angle_rad):.1f}-{math.degrees(launcher.max_launch_angle_rad):.1f} deg"
        )
    return th


def check_site(site: LaunchSite, geometry: PitGeometry, radius_m: float) -> None:
    """A site the coast maths can plan: below the tube exit by more than the bot's radius, and pit-sized."""
    if not isinstance(site, LaunchSite) or not isinstance(geometry, PitGeometry):
        raise InputError("site must be a LaunchSite and geometry a PitGeometry")
    if max(site.x_m, -site.z_m) > MAX_DISTANCE_M:
        raise FieldError("site", f"x_m, z_m must be within {MAX_DISTANCE_M:g} m, got ({site.x_m}, {site.z_m})")
    if site.z_m + radius_m >= 0.0:
        raise FieldError(
            "site.z_m", f"must be more than the bot radius ({radius_m:g} m) below the launcher, got {site.z_m}"
        )


def lip_depth_geometry(
    lip_distance_m: float, depth_m: float, far_wall_distance_m: float | None, radius_m: float
) -> PitGeometry:
    """The paper's (lip, depth) pit, checked: the far wall DEFAULT_PIT_WIDTH_M past the lip if not given."""
    d = number("lip_distance_m", lip_distance_m, positive=True)
    h = number("depth_m", depth_m, positive=True)
    if max(d, h) > MAX_DISTANCE_M:
        raise InputError(f"lip_distance_m and depth_m must be within {MAX_DISTANCE_M:g} m, got {d}, {h}")
    if h <= radius_m:
        raise FieldError("depth_m", f"{h} must exceed the bot radius ({radius_m:g} m)")
    far = (
        d + DEFAULT_PIT_WIDTH_M
        if far_wall_distance_m is None
        else number("far_wall_distance_m", far_wall_distance_m, positive=True)
    )
    return PitGeometry(lip_distance_m=d, floor_depth_m=h, far_wall_distance_m=far)
