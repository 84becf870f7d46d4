"""Spring stroke dynamics: a lumped-mass chain spring pushing the plate and the bot up the tube.

The PC105 spring is split into `segments` equal springs (rate n k each) with its mass lumped at the
nodes; the pusher plate (plate + frame) rides on the last node and the bot sits on the plate. Gravity
acts along the tube (g sin theta). Losses are modelled as a force-proportional (hysteretic) factor:
the spring pushes with eta * k * compression, so the work it delivers is eta times its stored energy;
eta is drawn per run. The bot separates when the plate stops pushing it (the contact force, which is
proportional to the force of the last spring segment, reaches zero). Integrated with RK4 across N
runs at once; nothing here uses the solver's closed-form energy balance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SpringParams:
    """The chain's physical values come from the world's truth (truth.Truth.spring()), never defaults."""

    spring_constant_npm: float
    spring_mass_kg: float
    plate_mass_kg: float
    segments: int = 3
    step_s: float = 5e-5
    max_stroke_time_s: float = 0.2


@dataclass
class LaunchResult:
    speed_mps: FloatArray  # (N,) bot speed along the tube at separation
    stroke_time_s: FloatArray  # (N,) latch release -> separation
    # acceleration pulse of the bot along the tube axis (inertial, without gravity) on a shared grid
    pulse_t_s: FloatArray  # (K,)
    pulse_accel_mps2: FloatArray  # (N, K), zero after separation


def launch(
    params: SpringParams,
    compression_m: FloatArray,
    efficiency: FloatArray,
    launch_angle_rad: FloatArray | float,
    bot_mass_kg: FloatArray | float,
    gravity_mps2: float,
    record_pulse: bool = False,
) -> LaunchResult:
    """Integrate the stroke for N runs; returns speed at separation and the contact-force pulse."""
    x = np.atleast_1d(np.asarray(compression_m, dtype=float))
    n_runs = x.size
    eta = np.broadcast_to(np.asarray(efficiency, dtype=float), (n_runs,))
    theta = np.broadcast_to(np.asarray(launch_angle_rad, dtype=float), (n_runs,))
    m_bot = np.broadcast_to(np.asarray(bot_mass_kg, dtype=float), (n_runs,))
    if np.any(x < 0) or np.any(eta <= 0):
        raise ValueError("compression must be >= 0 and efficiency > 0")
    nseg = params.segments
    k_seg = params.spring_constant_npm * nseg
    m_node = np.full(nseg, params.spring_mass_kg / nseg)  # nodes 1..n (node 0 is the fixed base)
    m_node[-1] = params.spring_mass_kg / (2 * nseg) + params.plate_mass_kg
    g_ax = gravity_mps2 * np.sin(theta)  # deceleration along the tube
    # displacement from natural length: node i at -x (1 - i/n) -> compressed
    frac = np.arange(1, nseg + 1) / nseg
    # node i of a uniformly compressed spring, base fixed, end at -x: u_i = -x * i / n
    u = -x[:, None] * frac[None, :]
    v = np.zeros_like(u)
    attached = np.ones(n_runs, dtype=bool)
    speed = np.zeros(n_runs)
    t_sep = np.full(n_runs, np.nan)
    h = params.step_s
    masses = np.broadcast_to(m_node, (n_runs, nseg)).copy()

    def accel(uu: FloatArray, vv: FloatArray, att: NDArray[np.bool_]) -> FloatArray:
        ext = np.diff(np.concatenate([np.zeros((n_runs, 1)), uu], axis=1), axis=1)  # (N, n)
        tension = eta[:, None] * k_seg * ext
        f = -tension.copy()
        f[:, :-1] += tension[:, 1:]
        m = masses.copy()
        m[:, -1] += np.where(att, m_bot, 0.0)
        return f / m - g_ax[:, None]

    pulse_t: list[float] = []
    pulse_a: list[FloatArray] = []
    t = 0.0
    while attached.any() and t < params.max_stroke_time_s:
        k1v = accel(u, v, attached)
        k1u = v
        k2v = accel(u + 0.5 * h * k1u, v + 0.5 * h * k1v, attached)
        k2u = v + 0.5 * h * k1v
        k3v = accel(u + 0.5 * h * k2u, v + 0.5 * h * k2v, attached)
        k3u = v + 0.5 * h * k2v
        k4v = accel(u + h * k3u, v + h * k3v, attached)
        k4u = v + h * k3v
        u_new = u + h / 6.0 * (k1u + 2 * k2u + 2 * k3u + k4u)
        v_new = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if record_pulse:
            pulse_t.append(t)
            pulse_a.append(np.where(attached, k1v[:, -1] + g_ax, 0.0))
        # separation: the last segment reaches its natural length (contact force -> 0)
        e_old = u[:, -1] - (u[:, -2] if nseg > 1 else 0.0)
        e_new = u_new[:, -1] - (u_new[:, -2] if nseg > 1 else 0.0)
        sep = attached & (e_new >= 0.0)
        if sep.any():
            w = np.clip(-e_old[sep] / np.maximum(e_new[sep] - e_old[sep], 1e-300), 0.0, 1.0)
            speed[sep] = v[sep, -1] + w * (v_new[sep, -1] - v[sep, -1])
            t_sep[sep] = t + w * h
            attached &= ~sep
        u, v = u_new, v_new
        t += h
    if attached.any():
        raise ValueError("spring stroke did not separate within max_stroke_time_s")
    if record_pulse:
        return LaunchResult(speed, t_sep, np.array(pulse_t), np.stack(pulse_a, axis=1))
    return LaunchResult(speed, t_sep, np.zeros(0), np.zeros((n_runs, 0)))
