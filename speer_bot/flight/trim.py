"""The bot's side of the ignition trim: the shared decision (speer_common.trim.check_trim, the
closed-loop contract) plus the counters telemetry reports for every refused trim.

Forged and replayed trims never reach the core (the link layer refuses and counts them); what
the core refuses is a trim that is authentic but late, out of its bounds, for another plan, or
arriving outside the coast. The kind a refusal is counted under comes from the numbers, the
reason text from check_trim.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from speer_common.trim import TrimDecision, TrimPolicy, check_trim

__all__ = ["TrimCounters", "TrimDecision", "TrimPolicy", "judge_trim"]

REFUSAL_KINDS = ("late", "out_of_bounds", "invalid", "wrong_plan", "not_in_coast", "inconsistent", "refused")


@dataclass
class TrimCounters:
    accepted: int = 0
    refused: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REFUSAL_KINDS, 0))

    def refuse(self, kind: str) -> None:
        self.refused[kind] = self.refused.get(kind, 0) + 1

    @property
    def refused_total(self) -> int:
        return sum(self.refused.values())

    def as_counters(self) -> dict[str, int]:
        out = {"trims_accepted": self.accepted, "trims_refused": self.refused_total}
        out.update({f"trims_refused_{k}": v for k, v in self.refused.items()})
        return out


def judge_trim(
    planned_ignition_s: float, new_ignition_s: float, now_since_separation_s: float, policy: TrimPolicy
) -> tuple[TrimDecision, str]:
    """check_trim's decision and the counter it goes under when refused."""
    decision = check_trim(planned_ignition_s, new_ignition_s, now_since_separation_s, policy)
    if decision.accepted:
        return decision, ""
    if not all(math.isfinite(x) for x in (planned_ignition_s, new_ignition_s, now_since_separation_s)):
        kind = "invalid"
    elif abs(new_ignition_s - planned_ignition_s) > policy.max_abs_trim_s:
        kind = "out_of_bounds"
    elif (
        now_since_separation_s > planned_ignition_s - policy.deadline_s(planned_ignition_s)
        or new_ignition_s <= now_since_separation_s
    ):
        kind = "late"
    else:
        kind = "refused"
    return decision, kind
