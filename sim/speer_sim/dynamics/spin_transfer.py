"""Spin transfer from the two launcher wheels to the bot, and the loading attitude.

Mechanical convention of the launcher (ours, fixed here): wheel 0 drives the bot about its body +z
axis (the thrust axis), wheel 1 about its body +y axis; with no slip a wheel speed w gives a body
rate w r_w / r_b. Slip (and effective-radius error) scales each wheel's transfer by (1 - s), s drawn
per wheel and run. The loader puts the bot into the launcher so that, if the commanded wheel speeds
were right, the spin would be along the plan's mean-thrust axis a with the thruster at the plan's cone
phase at ignition: the attitude at ignition from the plan's cone definition, rotated back by the
plan's spin over the ignition time. The angular velocity the bot actually gets comes only from the
wheel speeds through this transfer, never from the plan's spin rate.

When the loading attitude holds: at tube exit (separation, flight t = 0), the instant the plan's
ignition time counts from. The bot spins in the wheels before and during the stroke; the launcher
opens the latch so that, after the nominal stroke, the bot leaves the tube with this attitude. A
latch opening dt off the command leaves it advanced by w dt (Monte Carlo's release_err_s). Monte
Carlo (montecarlo.fly_plans) and the world (world.SimWorld.release) both start the flight from it.

Frames. The plan lives in the launch frame: x horizontal along the launcher's azimuth (toward the
pit), y left, z up, origin at the tube exit. The simulated world (terrain, target, ray casts, the
bot's truth) lives in the terrain frame: the scenario's frame, same origin and z, with the launch
frame's x at `launcher_pose.azimuth_deg` left of its x. Everything a plan gives in the launch frame
(loading attitude, thrust axis, launch direction) enters the world rotated by Rz(azimuth):
`launch_to_terrain`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

# the loading attitude is the launcher's command (the loader's, the latch timing's), defined once in
# speer_common/loading.py: the world takes it as given and integrates what the wheels really do
from speer_common.loading import loading_attitude, thrust_direction_at_ignition

__all__ = ["body_rates", "elevation_turn", "launch_to_terrain", "loading_attitude", "thrust_direction_at_ignition"]

FloatArray = NDArray[np.float64]


def launch_to_terrain(azimuth_rad: float) -> FloatArray:
    """Quaternion (4,) of Rz(azimuth): launch-frame vectors and attitudes into the terrain frame
    (q_terrain = launch_to_terrain(az) * q_launch)."""
    return np.array([math.cos(0.5 * azimuth_rad), 0.0, 0.0, math.sin(0.5 * azimuth_rad)])


def elevation_turn(rad: FloatArray | float) -> FloatArray:
    """Quaternions (..., 4) raising a launch-frame direction by rad (x toward z: -rad about y): the tube
    off its commanded elevation, and the bot held in it (q_true = elevation_turn(err) * q_launch)."""
    r = np.asarray(rad, dtype=float)
    zero = np.zeros_like(r)
    return np.stack([np.cos(0.5 * r), zero, -np.sin(0.5 * r), zero], axis=-1)


def body_rates(
    w0: FloatArray | float,
    w1: FloatArray | float,
    slip0: FloatArray | float,
    slip1: FloatArray | float,
    bot_radius_m: float,
    wheel_radius_m: float,
) -> FloatArray:
    """Body-frame angular velocity (N, 3) given to the bot by wheel speeds (rad/s) with slip; the
    radii are the world's truth (truth.Truth: the real bot and wheels)."""
    ratio = wheel_radius_m / bot_radius_m
    w0a = np.atleast_1d(np.asarray(w0, dtype=float))
    w1a = np.atleast_1d(np.asarray(w1, dtype=float))
    s0 = np.broadcast_to(np.asarray(slip0, dtype=float), w0a.shape)
    s1 = np.broadcast_to(np.asarray(slip1, dtype=float), w1a.shape)
    n = max(w0a.size, w1a.size, s0.size, s1.size)
    out = np.zeros((n, 3))
    out[:, 1] = ratio * w1a * (1.0 - s1)
    out[:, 2] = ratio * w0a * (1.0 - s0)
    return out
