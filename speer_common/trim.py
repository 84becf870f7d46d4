"""The ignition-trim rule both ends apply (launcher before uplinking, bot before accepting).

The launcher measures the exit speed, re-solves the ignition time (speer_launcher/flight_dynamics/
retime.py) and uplinks the new time as an IgnitionTrim (msg_defs/msg/IgnitionTrim.msg). A trim only
helps if it is small (a big one means a wrong measurement, not a wrong spring) and arrives while the
bot can still act on it, so the bot refuses one that is out of bound, late, or in the past, and then
flies the plan it already has: a refused trim is never worse than no trim. Times count from
separation (the bot leaving the tube), as ignition_time_s does everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from speer_common.plan import require_finite


@dataclass(frozen=True)
class TrimPolicy:
    """max_abs_trim_s: |new - planned| allowed (s). deadline_before_ignition_s: a trim must be decided
    this long before the *planned* ignition (s), so the link has time to carry it and the bot to arm
    on it; on a short coast (Earth: ignition 1-2 s after separation, the light gates' reading ~0.7 s
    in) no more than deadline_share_of_ignition of the planned ignition time, and never less than
    min_deadline_s (the link's latency, p99 well under 0.1 s on the bench's LTE/Wi-Fi, with margin):
    a fixed second would refuse every trim of an Earth flight. Both ends take the deadline from the
    same plan, so they agree."""

    max_abs_trim_s: float = 0.150
    deadline_before_ignition_s: float = 1.0
    deadline_share_of_ignition: float = 0.3
    min_deadline_s: float = 0.25

    def __post_init__(self) -> None:
        require_finite("max_abs_trim_s", self.max_abs_trim_s, positive=True)
        require_finite("deadline_before_ignition_s", self.deadline_before_ignition_s, non_negative=True)
        require_finite("deadline_share_of_ignition", self.deadline_share_of_ignition, non_negative=True)
        require_finite("min_deadline_s", self.min_deadline_s, non_negative=True)

    def deadline_s(self, planned_ignition_s: float) -> float:
        """How long before the planned ignition a trim must be decided (s)."""
        short = max(self.min_deadline_s, self.deadline_share_of_ignition * planned_ignition_s)
        return min(self.deadline_before_ignition_s, short)


@dataclass(frozen=True)
class TrimDecision:
    accepted: bool
    reason: str  # "" when accepted; else what was refused, with the numbers

    def __bool__(self) -> bool:
        return self.accepted


def check_trim(
    planned_ignition_s: float,
    new_ignition_s: float,
    now_since_separation_s: float,
    policy: TrimPolicy | None = None,
) -> TrimDecision:
    """Accept or refuse moving the ignition from planned_ignition_s to new_ignition_s, decided at
    now_since_separation_s (all s since separation). Never raises on bad numbers: a NaN or infinite
    input is a refusal with its reason (the bot must keep flying its plan, not crash)."""
    pol = policy if policy is not None else TrimPolicy()
    for name, value in (
        ("planned ignition", planned_ignition_s),
        ("new ignition", new_ignition_s),
        ("now", now_since_separation_s),
    ):
        try:
            v = float(value)
        except (TypeError, ValueError):
            return TrimDecision(False, f"{name} is not a number ({value!r})")
        if not math.isfinite(v):
            return TrimDecision(False, f"{name} is not finite ({v})")
    planned, new, now = float(planned_ignition_s), float(new_ignition_s), float(now_since_separation_s)
    if now < 0.0:
        return TrimDecision(False, f"now {now:.3f} s is before separation (clock went backwards?)")
    trim = new - planned
    if abs(trim) > pol.max_abs_trim_s:
        return TrimDecision(
            False, f"trim {trim * 1e3:+.1f} ms out of bound (|trim| <= {pol.max_abs_trim_s * 1e3:.1f} ms)"
        )
    lead = pol.deadline_s(planned)
    deadline = planned - lead
    if now > deadline:
        return TrimDecision(
            False,
            f"late: now {now:.3f} s is past the deadline {deadline:.3f} s "
            f"({lead:.3f} s before the planned ignition {planned:.3f} s)",
        )
    if new <= now:
        return TrimDecision(False, f"new ignition {new:.3f} s is not after now {now:.3f} s")
    return TrimDecision(True, "")

