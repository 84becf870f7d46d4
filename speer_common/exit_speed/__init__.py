"""Exit-speed measurement cores: how fast the bot really left the tube, with its 1-sigma and, when a
reading cannot be trusted, the reason it is refused (the plan then flies open loop).

Two independent sources, one result type (ExitSpeedEstimate, the content of speer_msgs/ExitSpeed):
- light_gate.py: two photo-interrupters at the muzzle, GPIO edge timestamps (launcher side).
- bot_imu.py: the bot's own accelerometer pulse during the stroke (bot side, 16 g clipping).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

SOURCES = ("light_gate", "bot_imu")
PLAUSIBLE_REL = 0.20  # a reading outside the plan's speed +- 20 % is a broken sensor, not a spring


@dataclass(frozen=True)
class ExitSpeedEstimate:
    """speed_mps along the tube at separation (NaN when refused), sigma_mps its 1-sigma; separation_s:
    when the bot left the tube on the clock of the input samples (NaN when unknown)."""

    source: str
    valid: bool
    reason: str
    speed_mps: float
    sigma_mps: float
    separation_s: float = math.nan


def refused(source: str, reason: str, separation_s: float = math.nan) -> ExitSpeedEstimate:
    return ExitSpeedEstimate(source, False, reason, math.nan, math.nan, separation_s)


def check_plausible(
    est: ExitSpeedEstimate, plan_speed_mps: float, tolerance_rel: float = PLAUSIBLE_REL
) -> ExitSpeedEstimate:
    """Refuse a valid estimate that is NaN, has no finite sigma, or lies outside plan +- tolerance."""
    if not est.valid:
        return est
    if not (math.isfinite(est.speed_mps) and math.isfinite(est.sigma_mps) and est.sigma_mps >= 0.0):
        return replace(refused(est.source, f"estimate not finite (speed {est.speed_mps}, sigma {est.sigma_mps})"),
                       separation_s=est.separation_s)
    if not (math.isfinite(plan_speed_mps) and plan_speed_mps > 0.0):
        return replace(refused(est.source, f"plan speed {plan_speed_mps} is not a positive number"),
                       separation_s=est.separation_s)
    rel = est.speed_mps / plan_speed_mps - 1.0
    if abs(rel) > tolerance_rel:
        return refused(
            est.source,
            f"implausible: {est.speed_mps:.3f} m/s is {rel * 100:+.1f} % from the plan's {plan_speed_mps:.3f} m/s "
            f"(limit +-{tolerance_rel * 100:.0f} %)",
            est.separation_s,
        )
    return est
