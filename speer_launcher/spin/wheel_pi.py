"""Inner loop per wheel: a ramped setpoint, feedforward through the servo's nominal map (plus
the ramp's slope times the servo's lag) and a PI correction on the measured speed, with anti-windup.

Why each part: the servo's speed per pulse width varies with load and supply (the sim's wheel
runs about 8 % under its nominal map), so the integral finds it; the setpoint ramp limits the
wheel's tangential acceleration so the bot, held only by friction, does not slip on the wheel;
the command saturates at the servo's full pulse, and while it is saturated the integral stops
growing in the saturating direction (conditional integration) and is clamped, so a wheel that
cannot reach speed recovers at once when the target comes down. Units: rad/s of wheel speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class WheelPIConfig:
    kp: float = 0.6  # (rad/s command) per (rad/s error); tuned on the sim wheel (bench_spin)
    ki: float = 1.0  # 1/s
    ramp_radps2: float = 8.0  # setpoint slew, rad/s^2 (bot no-slip limit, see the node docstring)
    max_command_radps: float = 14.66  # full pulse = the servo's 140 RPM no-load speed
    integral_limit_radps: float = 4.0  # the integral's share of the command, rad/s
    lag_s: float = 0.15  # the servo's time constant: feedforward of the ramp's slope through it


@dataclass
class WheelPI:
    config: WheelPIConfig
    target_radps: float = 0.0
    ref_radps: float = 0.0  # the ramped setpoint
    integral: float = 0.0  # rad/s of command
    command_radps: float = 0.0
    saturated: bool = False

    def reset(self, speed_radps: float = 0.0) -> None:
        """Start from the wheel's present speed (a retarget from a spinning wheel does not jump)."""
        self.ref_radps = speed_radps
        self.integral = 0.0
        self.command_radps = speed_radps
        self.saturated = False

    def set_target(self, target_radps: float) -> None:
        if not math.isfinite(target_radps):
            raise ValueError(f"wheel target {target_radps!r} is not finite")
        self.target_radps = float(target_radps)

    @property
    def ramp_done(self) -> bool:
        return self.ref_radps == self.target_radps

    def update(self, measured_radps: float, dt_s: float) -> float:
        """One control step; returns the command (rad/s through the nominal servo map)."""
        c = self.config
        step = c.ramp_radps2 * dt_s
        err_ref = self.target_radps - self.ref_radps
        prev = self.ref_radps
        self.ref_radps = self.target_radps if abs(err_ref) <= step else self.ref_radps + math.copysign(step, err_ref)
        ff = self.ref_radps + (c.lag_s * (self.ref_radps - prev) / dt_s if dt_s > 0 else 0.0)
        err = self.ref_radps - measured_radps
        unsat = ff + c.kp * err + self.integral
        pushing_out = (unsat >= c.max_command_radps and err > 0) or (unsat <= -c.max_command_radps and err < 0)
        if not pushing_out:  # conditional integration: no wind-up into saturation
            lim = c.integral_limit_radps
            self.integral = min(max(self.integral + c.ki * err * dt_s, -lim), lim)
        u = ff + c.kp * err + self.integral
        self.saturated = abs(u) >= c.max_command_radps
        self.command_radps = min(max(u, -c.max_command_radps), c.max_command_radps)
        return self.command_radps
