"""Independent replay of a LaunchSolution for the solver tests.

Deliberately shares no code with the solver beyond reading the motor file: a point mass released
at (launch speed, angle), coasting under gravity, then from the ignition time the thrust T(t) of
the raw .eng points (own linear interpolation) along the coning body axis built from the plan's
fields, mass flow proportional to thrust, classic RK4 at a fixed step. Stops at floor contact of
the bot's centre (site z + radius) and returns the 3-D velocity there.
"""

from __future__ import annotations

import math

import numpy as np


def _thrust(times: list[float], thrusts: list[float], t: float) -> float:
    if t <= 0.0 or t >= times[-1]:
        return 0.0
    for k in range(1, len(times)):
        if t <= times[k]:
            w = (t - times[k - 1]) / (times[k] - times[k - 1])
            return thrusts[k - 1] + w * (thrusts[k] - thrusts[k - 1])
    return 0.0


def replay(sol, motor, radius_m: float, dt: float = 1e-3) -> tuple[float, np.ndarray, np.ndarray]:
    """(touchdown speed, velocity, position) of the plan flown open-loop."""
    times = [0.0] + [float(t) for t in motor.times_s if t > 0.0]
    thrusts = [0.0] + [float(f) for f, t in zip(motor.thrusts_n, motor.times_s, strict=False) if t > 0.0]
    impulse = sum(0.5 * (thrusts[k] + thrusts[k - 1]) * (times[k] - times[k - 1]) for k in range(1, len(times)))
    g = sol.gravity_mps2
    b = sol.thrust_axis_rad
    a = np.array([math.cos(b), 0.0, math.sin(b)])
    p = np.array([-math.sin(b), 0.0, math.cos(b)])
    q = np.cross(a, p)
    phi, w, alpha0, t_ign = sol.cone_angle_rad, sol.spin_rate_radps, sol.cone_phase_rad, sol.ignition_time_s
    floor = sol.site_z_m + radius_m

    def deriv(t: float, s: np.ndarray) -> np.ndarray:
        tau = t - t_ign
        f = _thrust(times, thrusts, tau)
        al = alpha0 + w * tau
        d = math.cos(phi) * a + math.sin(phi) * (math.cos(al) * p + math.sin(al) * q)
        acc = f / s[6] * d + np.array([0.0, 0.0, -g])
        mdot = -motor.propellant_mass_kg * f / impulse
        return np.concatenate([s[3:6], acc, [mdot]])

    th = sol.launch_angle_rad
    v0 = sol.launch_speed_mps
    # coast analytically to just before ignition, then integrate
    t = max(0.0, t_ign - 0.01)
    s = np.array(
        [
            v0 * math.cos(th) * t,
            0.0,
            v0 * math.sin(th) * t - 0.5 * g * t * t,
            v0 * math.cos(th),
            0.0,
            v0 * math.sin(th) - g * t,
            sol.bot_mass_kg,
        ]
    )
    t_end = t_ign + motor.times_s[-1] + 60.0
    while t < t_end:
        k1 = deriv(t, s)
        k2 = deriv(t + dt / 2, s + dt / 2 * k1)
        k3 = deriv(t + dt / 2, s + dt / 2 * k2)
        k4 = deriv(t + dt, s + dt * k3)
        n = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if n[2] <= floor:
            w_ = (s[2] - floor) / (s[2] - n[2])
            v = s[3:6] + w_ * (n[3:6] - s[3:6])
            return float(np.linalg.norm(v)), v, s[:3] + w_ * (n[:3] - s[:3])
        s, t = n, t + dt
    raise AssertionError("replay never reached the floor")
