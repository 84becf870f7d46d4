"""The loading attitude: how the bot must sit in the launcher for a plan's cone to come out right.

Why shared: it is a command, not physics. The launcher's loader (and its latch timing) must put the
bot's body axes where the plan says; the spin loop's target body rate is R^T (omega a) in those
axes; the simulated world takes it as the loader's command (EVENT_LOAD_ATTITUDE) and then integrates
what really happens. Conventions (spin_transfer.py, LaunchSolution.msg): launch frame x along the
azimuth, z up; body z is the thrust axis; wheel 0 drives body +z, wheel 1 body +y; the mean-thrust
axis a = (cos beta, 0, sin beta); at ignition the thrust axis sits at cone angle phi around a at
cone phase alpha (measured from p = (-sin beta, 0, cos beta) toward a x p). At tube exit (flight
t = 0) the attitude is the ignition attitude rotated back about a by the spin over the ignition time.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from speer_common.plan import LaunchSolution

FloatArray = NDArray[np.float64]


def thrust_direction_at_ignition(thrust_axis_rad: float, cone_angle_rad: float, cone_phase_rad: float) -> FloatArray:
    """b_z at ignition: cos(phi) a + sin(phi) (cos(alpha) p + sin(alpha) a x p)."""
    a = np.array([math.cos(thrust_axis_rad), 0.0, math.sin(thrust_axis_rad)])
    p = np.array([-math.sin(thrust_axis_rad), 0.0, math.cos(thrust_axis_rad)])
    axp = np.cross(a, p)
    return math.cos(cone_angle_rad) * a + math.sin(cone_angle_rad) * (
        math.cos(cone_phase_rad) * p + math.sin(cone_phase_rad) * axp
    )


def loading_attitude(
    thrust_axis_rad: float,
    cone_angle_rad: float,
    cone_phase_rad: float,
    spin_rate_radps: float,
    ignition_time_s: float,
    wheel_speeds_radps: tuple[float, float],
) -> FloatArray:
    """Quaternion (w, x, y, z), body -> launch frame, of the bot as it leaves the launcher (t = 0)."""
    a = np.array([math.cos(thrust_axis_rad), 0.0, math.sin(thrust_axis_rad)])
    bz = thrust_direction_at_ignition(thrust_axis_rad, cone_angle_rad, cone_phase_rad)
    bz /= np.linalg.norm(bz)
    perp = a - float(a @ bz) * bz
    w0, w1 = wheel_speeds_radps
    if np.linalg.norm(perp) > 1e-9:
        # roll: wheel-1 axis b_y on the side that makes (0, w1, w0) point along a
        sign = 1.0 if (w1 * (w0 if abs(w0) > 1e-12 else 1.0)) >= 0.0 else -1.0
        by = sign * perp / np.linalg.norm(perp)
    else:  # cone angle zero: roll is free; keep b_y toward launch-frame +y
        ref = np.array([0.0, 1.0, 0.0])
        by = ref - float(ref @ bz) * bz
        by /= np.linalg.norm(by)
    bx = np.cross(by, bz)
    r_ign = Rotation.from_matrix(np.column_stack([bx, by, bz]))
    r_load = Rotation.from_rotvec(-spin_rate_radps * ignition_time_s * a) * r_ign
    x, y, z, w = r_load.as_quat()
    q = np.array([w, x, y, z])
    return q if q[0] >= 0.0 else -q


def plan_loading_attitude(p: LaunchSolution) -> FloatArray:
    """The attitude the loader gives the bot for this plan's commands."""
    return loading_attitude(
        p.thrust_axis_rad, p.cone_angle_rad, p.cone_phase_rad, p.spin_rate_radps, p.ignition_time_s,
        (float(p.wheel_speeds_radps[0]), float(p.wheel_speeds_radps[1])),
    )
