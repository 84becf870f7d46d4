"""Aim and release, pure: angle -> pulse from a calibration table, the positional servo's motion
at its speed limit, and the go/no-go check the latch opens on.

The release is the one irreversible act of the launcher, so it opens only on the sequencer's
command and only if every check passes against the committed plan: the plan is feasible (and the
one committed), the spring is held at the plan's compression (preload_state: HOLDING,
within tolerance, position certain, no Tic error), the wheels hold the spin (wheel_state: holding,
at target, feedback valid, no fault, each wheel near the plan's speed: the gyro loop moves them
off it only by the slip it corrects), the elevation servo was commanded to the plan's angle and
has settled, and every state is fresh. A refusal lists every failed check with its numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

PRELOAD_STATE_HOLDING = 2  # PreloadState.STATE_HOLDING


@dataclass(frozen=True)
class ServoCalibration:
    """Measured (angle, pulse) pairs of one servo, angles strictly increasing; linear in between.
    Angles outside the table are refused: the table is what was measured."""

    name: str
    angles_rad: tuple[float, ...]
    pulses_s: tuple[float, ...]

    @classmethod
    def build(cls, name: str, angles: Sequence[float], pulses: Sequence[float]) -> ServoCalibration:
        a, p = tuple(float(x) for x in angles), tuple(float(x) for x in pulses)
        if len(a) < 2 or len(a) != len(p):
            raise ValueError(f"{name} calibration: need >= 2 angle/pulse pairs of equal count, got {len(a)}/{len(p)}")
        if not all(math.isfinite(x) for x in a + p):
            raise ValueError(f"{name} calibration: non-finite entry")
        if any(y <= x for x, y in pairwise(a)):
            raise ValueError(f"{name} calibration: angles must increase strictly: {list(a)}")
        if not all(500e-6 <= x <= 2500e-6 for x in p):
            raise ValueError(f"{name} calibration: pulses must be 500-2500 us: {[round(x * 1e6) for x in p]} us")
        if any((q - x) * (p[1] - p[0]) <= 0 for x, q in pairwise(p)):
            raise ValueError(f"{name} calibration: pulses must be strictly monotonic in angle")
        return cls(name, a, p)

    @property
    def range_text(self) -> str:
        lo, hi = self.angles_rad[0], self.angles_rad[-1]
        return f"{lo:.4f}-{hi:.4f} rad ({math.degrees(lo):.1f}-{math.degrees(hi):.1f} deg)"

    def check(self, angle_rad: float) -> str | None:
        if not math.isfinite(angle_rad):
            return f"{self.name} angle {angle_rad!r} is not finite"
        if not self.angles_rad[0] <= angle_rad <= self.angles_rad[-1]:
            return (
                f"{self.name} angle {angle_rad:.4f} rad ({math.degrees(angle_rad):.2f} deg) outside the servo's "
                f"calibrated {self.range_text}"
            )
        return None

    def pulse(self, angle_rad: float) -> float:
        reason = self.check(angle_rad)
        if reason:
            raise ValueError(reason)
        return float(np.interp(angle_rad, self.angles_rad, self.pulses_s))

    def angle(self, pulse_s: float) -> float:
        """Inverse (the angle a measured pulse stands for), for the state topic."""
        p, a = np.asarray(self.pulses_s), np.asarray(self.angles_rad)
        if p[0] > p[-1]:
            p, a = p[::-1], a[::-1]
        return float(np.interp(pulse_s, p, a))

    def max_slope_s_per_rad(self) -> float:
        a, p = self.angles_rad, self.pulses_s
        return max(abs((p[i + 1] - p[i]) / (a[i + 1] - a[i])) for i in range(len(a) - 1))


def maestro_speed_units(cal: ServoCalibration, speed_radps: float) -> int:
    """Maestro Set Speed value (quarter-us per 10 ms) that keeps the servo under speed_radps on
    the steepest part of its table (at least 1: 0 would mean unlimited)."""
    qus_per_s = speed_radps * cal.max_slope_s_per_rad() * 4e6
    return max(1, min(0x3FFF, int(qus_per_s / 100.0)))


@dataclass(frozen=True)
class PlanView:
    feasible: bool
    site_id: int
    launch_angle_rad: float
    spring_compression_m: float
    wheel_speeds_radps: tuple[float, float]


@dataclass(frozen=True)
class PreloadView:
    state: int
    compression_m: float
    position_uncertain: bool
    error_status: int
    age_s: float


@dataclass(frozen=True)
class WheelView:
    phase: str
    at_target: bool
    feedback_valid: bool
    fault: bool
    speed_radps: tuple[float, float]
    age_s: float


@dataclass(frozen=True)
class ElevationView:
    target_rad: float | None  # the last commanded elevation (None: never commanded)
    settled: bool


@dataclass(frozen=True)
class ReleaseTolerances:
    preload_m: float = 0.0005
    wheel_rel: float = 0.10  # measured wheel speed vs the plan's: slip correction stays well inside
    elevation_rad: float = math.radians(0.2)
    max_age_s: float = 1.0


def release_failures(
    plan: PlanView | None,
    preload: PreloadView | None,
    wheels: WheelView | None,
    elevation: ElevationView,
    latch_closed: bool,
    tol: ReleaseTolerances,
) -> list[str]:
    """Every failed check, with numbers; empty = release."""
    bad: list[str] = []
    if not latch_closed:
        bad.append("latch already open (released); close it for the next bot")
    if plan is None:
        bad.append("no committed plan on the solution topic")
        return bad
    if not plan.feasible:
        bad.append("the committed plan is infeasible")
    if preload is None:
        bad.append("no preload_state received")
    else:
        if preload.age_s > tol.max_age_s:
            bad.append(f"preload_state {preload.age_s:.2f} s old (limit {tol.max_age_s:g} s)")
        if preload.state != PRELOAD_STATE_HOLDING:
            bad.append(f"preload state {preload.state}, not HOLDING ({PRELOAD_STATE_HOLDING})")
        err = preload.compression_m - plan.spring_compression_m
        if not abs(err) <= tol.preload_m:
            bad.append(
                f"spring compression {preload.compression_m * 1e3:.2f} mm vs plan "
                f"{plan.spring_compression_m * 1e3:.2f} mm ({err * 1e3:+.2f} mm, "
                f"tolerance {tol.preload_m * 1e3:.2f} mm)"
            )
        if preload.position_uncertain:
            bad.append("stepper position uncertain")
        if preload.error_status:
            bad.append(f"Tic error status 0x{preload.error_status:04x}")
    if wheels is None:
        bad.append("no wheel_state received")
    else:
        if wheels.age_s > tol.max_age_s:
            bad.append(f"wheel_state {wheels.age_s:.2f} s old (limit {tol.max_age_s:g} s)")
        if wheels.fault or not wheels.feedback_valid:
            bad.append("spin wheels in fault or feedback invalid")
        if wheels.phase != "holding" or not wheels.at_target:
            bad.append(f"spin not held at target (phase {wheels.phase}, at_target {wheels.at_target})")
        for i, (m, w) in enumerate(zip(wheels.speed_radps, plan.wheel_speeds_radps, strict=True)):
            lim = tol.wheel_rel * max(abs(w), 1.0)
            if not abs(m - w) <= lim:
                bad.append(f"wheel {i} at {m:.3f} rad/s vs plan {w:.3f} rad/s (tolerance {lim:.3f} rad/s)")
    if elevation.target_rad is None:
        bad.append("elevation never commanded")
    else:
        err = elevation.target_rad - plan.launch_angle_rad
        if not abs(err) <= tol.elevation_rad:
            bad.append(
                f"elevation commanded {math.degrees(elevation.target_rad):.3f} deg vs plan "
                f"{math.degrees(plan.launch_angle_rad):.3f} deg (tolerance {math.degrees(tol.elevation_rad):.3f} deg)"
            )
        if not elevation.settled:
            bad.append("elevation servo still moving")
    return bad


@dataclass
class ServoMotion:
    """A positional servo driven at a speed limit: where its pulse is at a time (sim and the
    settle estimate). Pulses jump when the channel was off, as the Maestro's do."""

    speed_s_per_s: float  # pulse-width change per second at the speed limit
    pulse_s: float = 0.0
    target_s: float = 0.0
    t_s: float = 0.0

    def command(self, target_s: float, now_s: float) -> float:
        """Returns the time the move needs."""
        self.advance(now_s)
        self.target_s = float(target_s)
        if self.pulse_s == 0.0:
            self.pulse_s = self.target_s
        return abs(self.target_s - self.pulse_s) / self.speed_s_per_s

    def advance(self, now_s: float) -> float:
        dt = max(now_s - self.t_s, 0.0)
        self.t_s = max(self.t_s, now_s)
        step = self.speed_s_per_s * dt
        d = self.target_s - self.pulse_s
        self.pulse_s = self.target_s if abs(d) <= step else self.pulse_s + math.copysign(step, d)
        return self.pulse_s
