"""Soft limits of the spring preload and the check of a goal against them (pure).

The spring may be compressed only within its usable travel (max_compression_m) and within the
stepper/cable force limit (max_spring_force_n = k x): the lower of the two bounds a goal. A goal
is a compression in metres or the plan's Tic target in microsteps (LaunchSolution's
stepper_target_microsteps); both are refused with the limit and the numbers when beyond it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from speer_common.plan import LauncherParams


class GoalRefusedError(ValueError):
    """A preload goal or service call that cannot be run; the message names the reason."""


@dataclass(frozen=True)
class PreloadLimits:
    spring_constant_npm: float
    max_compression_m: float
    max_spring_force_n: float
    microsteps_per_m: float

    @classmethod
    def from_launcher(cls, lp: LauncherParams) -> PreloadLimits:
        return cls(lp.spring_constant_npm, lp.max_compression_m, lp.max_spring_force_n, lp.stepper_microsteps_per_m)

    @property
    def max_safe_compression_m(self) -> float:
        return min(self.max_compression_m, self.max_spring_force_n / self.spring_constant_npm)

    @property
    def max_safe_steps(self) -> int:
        return math.floor(self.max_safe_compression_m * self.microsteps_per_m + 1e-9)

    def to_m(self, steps: float) -> float:
        return steps / self.microsteps_per_m

    def to_steps(self, m: float) -> int:
        return round(m * self.microsteps_per_m)

    def force_n(self, compression_m: float) -> float:
        return self.spring_constant_npm * max(compression_m, 0.0)

    def check_compression(self, target_m: float) -> int:
        """Tic target (microsteps) for a compression in m, or GoalRefusedError naming the limit."""
        if not math.isfinite(target_m):
            raise GoalRefusedError(f"target compression {target_m} m is not a finite number")
        if target_m < 0.0:
            raise GoalRefusedError(
                f"target compression {target_m * 1e3:.2f} mm is negative (the spring only compresses)"
            )
        self._check_m(target_m, f"{target_m * 1e3:.2f} mm")
        return self.to_steps(target_m)

    def check_steps(self, steps: int) -> int:
        """A plan's Tic target (microsteps) checked against the same limits."""
        if steps < 0:
            raise GoalRefusedError(f"target {steps} microsteps is negative (the spring only compresses)")
        self._check_m(self.to_m(steps), f"{steps} microsteps ({self.to_m(steps) * 1e3:.2f} mm)")
        return int(steps)

    def _check_m(self, x: float, what: str) -> None:
        if x > self.max_compression_m + 1e-12:
            raise GoalRefusedError(
                f"target {what} is beyond the spring's travel {self.max_compression_m * 1e3:.2f} mm"
            )
        force = self.spring_constant_npm * x
        if force > self.max_spring_force_n + 1e-9:
            raise GoalRefusedError(
                f"target {what} needs {force:.1f} N, beyond the force limit {self.max_spring_force_n:.1f} N "
                f"(k = {self.spring_constant_npm:g} N/m: at most {self.max_safe_compression_m * 1e3:.2f} mm)"
            )
