"""Exit speed from two muzzle light gates (HARDWARE.md "Muzzle light gates").

Two photo-interrupters `spacing_m` apart across the tube exit; gate 0 is the inner one, gate 1 the
muzzle. The bot cuts each beam (leading edge, `beam_broken=True`) and frees it again (trailing
edge); gpiod timestamps every edge in the kernel. Each edge type gives one interval between the
gates; speed = spacing / interval, averaged over the intervals present (leading and trailing edges
see independent jitter, the spacing error is common). Between the gates the bot already coasts
against gravity along the tube, so the mean speed over an interval is referred to the instant the
leading edge crosses gate 1, which marks separation on the launcher clock:
v_sep = spacing / dt - g sin(theta) dt / 2 (the bot was faster at the first gate, slower at the second;
the interval's mean speed holds at its midpoint, dt/2 before gate 1; the trailing edges' interval is
carried forward by the lead-to-trail time measured at gate 1). When the gate sits
`muzzle_gate_after_separation_m` past the point where the bot leaves the plate (the spring's natural
length; launcher geometry), the speed is carried back to separation with the same deceleration,
v_sep^2 = v_1^2 + 2 g sin(theta) d, and separation_s moves back by the time that took.

1 sigma: (sigma_v / v)^2 = (spacing_sigma / spacing)^2 + 2 jitter^2 / (dt^2 n), n intervals.
Refused, with the reason: no edges, a gate that fired alone, an interval <= 0, a clock that went
backwards on a line, a non-finite input, or a speed outside the plan's +- 20 %.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from speer_common.exit_speed import PLAUSIBLE_REL, ExitSpeedEstimate, check_plausible, refused
from speer_common.plan import require_finite

SOURCE = "light_gate"


@dataclass(frozen=True)
class GateEdge:
    """One GPIO edge event: gate 0 (inner) or 1 (muzzle); beam_broken: the bot entered the beam
    (False: the beam came back); timestamp_ns: the kernel's timestamp (gpiod EdgeEvent.timestamp_ns)."""

    gate: int
    beam_broken: bool
    timestamp_ns: int


@dataclass(frozen=True)
class LightGateConfig:
    """spacing_m, spacing_sigma_m: gate spacing as measured, and its 1-sigma tolerance (m);
    timestamp_jitter_s: 1-sigma of one edge's kernel timestamp (s; UNCONFIRMED, measure on the bench)."""

    spacing_m: float = 0.030
    spacing_sigma_m: float = 1.0e-4
    timestamp_jitter_s: float = 20.0e-6
    muzzle_gate_after_separation_m: float = 0.0
    plausible_rel: float = PLAUSIBLE_REL

    def __post_init__(self) -> None:
        require_finite("light gate spacing_m", self.spacing_m, positive=True)
        require_finite("light gate spacing_sigma_m", self.spacing_sigma_m, non_negative=True)
        require_finite("light gate timestamp_jitter_s", self.timestamp_jitter_s, non_negative=True)
        require_finite("light gate muzzle_gate_after_separation_m", self.muzzle_gate_after_separation_m,
                       non_negative=True)
        require_finite("light gate plausible_rel", self.plausible_rel, positive=True)


def estimate(
    edges: Sequence[GateEdge],
    plan_speed_mps: float,
    config: LightGateConfig | None = None,
    *,
    launch_angle_rad: float = 0.0,
    gravity_mps2: float = 0.0,
) -> ExitSpeedEstimate:
    """Speed at separation from the edge events of one launch, in the order gpiod delivered them.
    separation_s of the result: the leading edge at gate 1, in seconds of the edges' clock."""
    cfg = config if config is not None else LightGateConfig()
    if not (math.isfinite(launch_angle_rad) and math.isfinite(gravity_mps2) and gravity_mps2 >= 0.0):
        return refused(SOURCE, f"launch angle {launch_angle_rad} or gravity {gravity_mps2} not a finite number")
    if not edges:
        return refused(SOURCE, "no gate edges")
    last: dict[int, int] = {}
    first_edge: dict[tuple[int, bool], int] = {}
    for e in edges:
        if e.gate not in (0, 1):
            return refused(SOURCE, f"edge on unknown gate {e.gate!r} (gates 0 and 1)")
        t = int(e.timestamp_ns)
        if e.gate in last and t < last[e.gate]:
            return refused(SOURCE, f"clock went backwards on gate {e.gate}: {t} ns after {last[e.gate]} ns")
        last[e.gate] = t
        first_edge.setdefault((e.gate, bool(e.beam_broken)), t)
    fired = sorted({g for g, _b in first_edge})
    if len(fired) < 2:
        return refused(SOURCE, f"only gate {fired[0]} fired: no interval")
    intervals: list[tuple[float, bool]] = []
    for broken in (True, False):
        a, b = first_edge.get((0, broken)), first_edge.get((1, broken))
        if a is None or b is None:
            continue
        dt = (b - a) * 1e-9
        if dt <= 0.0:
            return refused(
                SOURCE, f"gate interval {dt * 1e6:.1f} us is not positive ({'leading' if broken else 'trailing'} edges)"
            )
        intervals.append((dt, broken))
    if not intervals:
        return refused(SOURCE, "the two gates saw no edge of the same kind (leading/trailing)")
    decel = gravity_mps2 * math.sin(launch_angle_rad)
    # each interval's mean speed holds at its midpoint; carried to the leading edge at gate 1 (the
    # trailing edges cross it later, by the measured lead-to-trail time there)
    lead1 = first_edge.get((1, True))
    trail1 = first_edge.get((1, False))
    lag = (trail1 - lead1) * 1e-9 if lead1 is not None and trail1 is not None and trail1 > lead1 else 0.0
    speeds = [cfg.spacing_m / dt - 0.5 * decel * dt + (0.0 if kind else decel * lag)
              for dt, kind in intervals]
    v1 = sum(speeds) / len(speeds)
    d = cfg.muzzle_gate_after_separation_m
    speed = math.sqrt(v1 * v1 + 2.0 * decel * d)
    back_s = (speed - v1) / decel if decel > 0.0 else d / v1
    dt_mean = sum(dt for dt, _k in intervals) / len(intervals)
    jitter_rel2 = 2.0 * cfg.timestamp_jitter_s**2 / (dt_mean**2 * len(intervals))
    rel = math.sqrt((cfg.spacing_sigma_m / cfg.spacing_m) ** 2 + jitter_rel2)
    sep_ns = first_edge.get((1, True))  # no leading edge at the muzzle: separation unknown (NaN)
    sep = math.nan if sep_ns is None else sep_ns * 1e-9 - back_s
    est = ExitSpeedEstimate(SOURCE, True, "", speed, speed * rel, sep)
    return check_plausible(est, plan_speed_mps, cfg.plausible_rel)
