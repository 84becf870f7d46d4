"""Drag-free coast in the launch plane (x forward, z up), from the tube exit at the origin.

z(x) = x tan(theta) - g x^2 / (2 v0^2 cos^2(theta)); the launch speed through a site (x_s, z_s) is
v0^2 = g x_s^2 / (2 cos^2(theta) (x_s tan(theta) - z_s)) (the paper's lip case, z_s = 0, reduces to
v0 = sqrt(d g / sin(2 theta))).
"""

from __future__ import annotations

import math

from speer_common.plan import InputError


def launch_speed(x_m: float, z_m: float, theta_rad: float, g: float) -> float:
    """Speed that carries the coast through (x, z) at launch angle theta; InputError if none does."""
    c = math.cos(theta_rad)
    drop = x_m * math.tan(theta_rad) - z_m
    if x_m <= 0.0 or c <= 0.0 or drop <= 0.0:
        raise InputError(
            f"no ballistic path at launch angle {math.degrees(theta_rad):.2f} deg passes x={x_m:.3f} m, z={z_m:.3f} m"
        )
    return math.sqrt(g * x_m * x_m / (2.0 * c * c * drop))


def height_at(x_m: float, v0: float, theta_rad: float, g: float) -> float:
    """Height of the coast at horizontal distance x (-inf if it never gets there: v0 = 0)."""
    c = math.cos(theta_rad)
    if v0 <= 0.0 or c <= 0.0:
        return 0.0 if x_m == 0.0 else -math.inf
    return x_m * math.tan(theta_rad) - g * x_m * x_m / (2.0 * v0 * v0 * c * c)


def time_to_height(z_m: float, v0: float, theta_rad: float, g: float) -> float:
    """Time (on the way down) at which the coast reaches height z (z below the apex)."""
    vz = v0 * math.sin(theta_rad)
    disc = vz * vz - 2.0 * g * z_m
    if disc < 0.0:
        raise InputError(f"coast apex is below z={z_m:.3f} m")
    return (vz + math.sqrt(disc)) / g


def state_at(t: float, v0: float, theta_rad: float, g: float) -> tuple[float, float, float, float]:
    """(x, z, vx, vz) at time t after separation (at the tube exit, the origin, at speed v0)."""
    vx = v0 * math.cos(theta_rad)
    vz0 = v0 * math.sin(theta_rad)
    return vx * t, vz0 * t - 0.5 * g * t * t, vx, vz0 - g * t


def arrival_time_sensitivity(z_m: float, v0: float, theta_rad: float, g: float) -> float:
    """v0 * d(t_arrival)/d(v0) at fixed angle: seconds of arrival shift per unit relative v0 error.

    A spring-efficiency error is relative in v0, so this is what turns it into ignition timing
    error; the smallest value is the least sensitive launch angle (DESIGN "Sensitivity").
    """
    s = math.sin(theta_rad)
    root = math.sqrt(v0 * v0 * s * s - 2.0 * g * z_m)
    return v0 * (s / g) * (1.0 + v0 * s / root)


def lip_crossing_site(
    lip_distance_m: float, crossing_height_m: float, floor_z_m: float, theta_rad: float, g: float
) -> tuple[float, float]:
    """(v0, x at floor_z) of the coast that passes (lip_distance, crossing_height): the paper's case."""
    v0 = launch_speed(lip_distance_m, crossing_height_m, theta_rad, g)
    t = time_to_height(floor_z_m, v0, theta_rad, g)
    return v0, v0 * math.cos(theta_rad) * t
