"""Launcher actuator dynamics: spin-wheel servos (first-order, rate- and speed-limited) and the
preload stepper (trapezoidal motion to a microstep target)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class WheelServo:
    """Parallax Feedback 360 under speed control: first-order lag, acceleration and speed limits.
    The speed limit is the real launcher's (truth.launcher.wheel_max_speed_radps)."""

    max_speed_radps: float
    time_constant_s: float = 0.15
    max_accel_radps2: float = 60.0
    speed_radps: float = 0.0
    target_radps: float = 0.0

    def command(self, target_radps: float) -> None:
        self.target_radps = max(-self.max_speed_radps, min(self.max_speed_radps, float(target_radps)))

    def step(self, dt: float) -> float:
        rate = (self.target_radps - self.speed_radps) / self.time_constant_s
        rate = max(-self.max_accel_radps2, min(self.max_accel_radps2, rate))
        dv = rate * dt
        err = self.target_radps - self.speed_radps
        self.speed_radps += dv if abs(dv) < abs(err) else err
        return self.speed_radps

    def settled(self, tol_radps: float = 0.05) -> bool:
        return abs(self.target_radps - self.speed_radps) <= tol_radps


@dataclass
class Stepper:
    """Pololu Tic driven stepper: trapezoidal profile toward a target position (microsteps)."""

    max_speed_steps_s: float = 20000.0
    max_accel_steps_s2: float = 40000.0
    position: float = 0.0
    velocity: float = 0.0
    target: int = 0

    def command(self, target_microsteps: int) -> None:
        self.target = int(target_microsteps)

    def step(self, dt: float) -> float:
        err = self.target - self.position
        if abs(err) < 0.5 and abs(self.velocity) < self.max_accel_steps_s2 * dt:
            self.position, self.velocity = float(self.target), 0.0
            return self.position
        stop_dist = self.velocity**2 / (2 * self.max_accel_steps_s2)
        direction = 1.0 if err > 0 else -1.0
        if abs(err) <= stop_dist and self.velocity * direction > 0:
            accel = -direction * self.max_accel_steps_s2
        else:
            accel = direction * self.max_accel_steps_s2
        v = max(-self.max_speed_steps_s, min(self.max_speed_steps_s, self.velocity + accel * dt))
        new = self.position + 0.5 * (self.velocity + v) * dt
        if (self.target - new) * direction < 0:  # would overshoot: land on target
            new, v = float(self.target), 0.0
        self.position, self.velocity = new, v
        return self.position

    def at_target(self) -> bool:
        return self.position == float(self.target) and self.velocity == 0.0
