"""Finite burn on a fixed per-motor grid: the solver's own model of the descent.

During the burn the bot (point mass, mass m0 - m_prop * I(t)/J) feels gravity and thrust T(t) along
the coning direction d(t) (see coning.py). Because d(t) is cos(phi) a + sin(phi) (rotating part),
the velocity and position changes are linear in four curve integrals that do not depend on the
aim:  A(t) = int T/m, A2(t) = int A, C(t) = int T/m exp(i omega s) ds, C2(t) = int C.
They are tabulated once per motor (and per spin rate) on the curve's knots subdivided to <= 1 ms,
with the trapezoid rule, so a whole plan costs a few small array operations instead of an ODE solve.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from speer_common.motor import Motor

MAX_STEP_S = 1.0e-3
MAX_SCALE = 12.0  # "impulse needed" is modelled up to this many times the motor's curve


def _cumtrapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out


@dataclass(frozen=True)
class SpinIntegrals:
    omega: float
    c: np.ndarray = field(repr=False)  # C(t), complex
    c2: np.ndarray = field(repr=False)  # C2(t), complex

    @property
    def c_end(self) -> complex:
        return complex(self.c[-1])

    @property
    def c2_end(self) -> complex:
        return complex(self.c2[-1])


class BurnTables:
    """Curve integrals for one motor on one bot mass. Build with burn_tables() (cached)."""

    def __init__(self, motor: Motor, mass_kg: float):
        knots = np.asarray(motor.times_s)
        pieces = [knots[:1]]
        for t0, t1 in itertools.pairwise(knots):
            n = max(1, math.ceil((t1 - t0) / MAX_STEP_S))
            pieces.append(np.linspace(t0, t1, n + 1)[1:])
        self.motor = motor
        self.mass_kg = mass_kg
        self.t = np.concatenate(pieces)
        self.burn_time_s = float(self.t[-1])
        self.thrust = np.asarray(motor.thrust(self.t))
        self.frac = np.asarray(motor.impulse_fraction(self.t))
        self.mass = mass_kg - motor.propellant_mass_kg * self.frac
        self.acc = self.thrust / self.mass
        self.a = _cumtrapz(self.acc, self.t)
        self.a2 = _cumtrapz(self.a, self.t)
        # Same curve shape scaled by s (thrust and propellant): A_b(s), A2_b(s) for the
        # "impulse needed" solve. acc_s = s T / (m0 - s m_p f).
        s = np.linspace(0.02, MAX_SCALE, 600)
        mp = motor.propellant_mass_kg
        acc_s = s[:, None] * self.thrust[None, :] / np.maximum(mass_kg - s[:, None] * mp * self.frac[None, :], 1e-6)
        dt = np.diff(self.t)
        a_s = np.zeros_like(acc_s)
        a_s[:, 1:] = np.cumsum(0.5 * (acc_s[:, 1:] + acc_s[:, :-1]) * dt, axis=1)
        a2_s = np.sum(0.5 * (a_s[:, 1:] + a_s[:, :-1]) * dt, axis=1)
        valid = s * mp < 0.9 * mass_kg
        self.scale = s[valid]
        self.scale_a_end = a_s[valid, -1]
        self.scale_a2_end = a2_s[valid]
        self.max_scale = float(self.scale[-1])  # needs past it clamp here: report them as "> max"

    @property
    def a_end(self) -> float:
        return float(self.a[-1])

    @property
    def a2_end(self) -> float:
        return float(self.a2[-1])

    def scale_for_delta_v(self, dv: float) -> tuple[float, float]:
        """(s, A2_b(s)) for the scaled motor whose straight burn gives A_b(s) = dv; clamped to
        [scale[0], max_scale] (the solver reports a need at max_scale as a lower bound)."""
        s = float(np.interp(dv, self.scale_a_end, self.scale))
        return s, float(np.interp(s, self.scale, self.scale_a2_end))

    def spin(self, omega: float) -> SpinIntegrals:
        return _spin(self, round(float(omega), 9))


@lru_cache(maxsize=64)
def _spin(tables: BurnTables, omega: float) -> SpinIntegrals:
    e = tables.acc * np.exp(1j * omega * tables.t)
    c = _cumtrapz(e, tables.t)
    return SpinIntegrals(omega=omega, c=c, c2=_cumtrapz(c, tables.t))


@lru_cache(maxsize=32)
def burn_tables(motor: Motor, mass_kg: float) -> BurnTables:
    return BurnTables(motor, mass_kg)
