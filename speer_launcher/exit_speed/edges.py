"""Muzzle light-gate edge streams, before the edge-to-speed core (speer_common/exit_speed/light_gate.py):
debouncing and cutting the stream into one launch. Pure: no rclpy, no gpiod, time passed in.

Bounce: a photo-interrupter's output chatters for microseconds as the beam's edge crosses the
detector (HARDWARE.md: "several edges within a few microseconds"). Edges on one line closer than
`min_gap_ns` to the previous edge form a burst; a burst counts as one edge at its *first*
timestamp (when the beam really changed) of the kind the line ends in, and a burst that ends where
it began (a spike) counts as nothing. A 4 cm sphere holds a beam for ~24 ms, so any gap below
~1 ms is safely bounce. Every line starts clear (beam unbroken): the tube is empty between launches.

One launch: the edges from the first one until `window_s` later (arrival time on the node's
clock); a bot crosses both gates and clears them within ~0.1 s at 1 m/s.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from speer_common.exit_speed.light_gate import GateEdge


@dataclass(frozen=True)
class Debounced:
    edges: list[GateEdge]
    bounces: int  # raw edges absorbed into bursts or spikes


def debounce(edges: Sequence[GateEdge], min_gap_ns: int) -> Debounced:
    """Collapse bursts per line (see the module docstring); keeps the delivery order."""
    out: list[GateEdge | None] = []
    bursts: dict[int, _Burst] = {}
    for e in edges:
        b = bursts.get(e.gate)
        if b is not None and e.timestamp_ns - b.t_last < min_gap_ns:
            b.t_last, b.end = e.timestamp_ns, e.beam_broken  # the same burst: time stays at its start
            out[b.index] = None if b.end == b.before else GateEdge(e.gate, b.end, b.t_first)
            continue
        bursts[e.gate] = _Burst(len(out), False if b is None else b.end, e.timestamp_ns, e.timestamp_ns, e.beam_broken)
        out.append(e)
    kept = [e for e in out if e is not None]
    return Debounced(kept, len(edges) - len(kept))


@dataclass
class _Burst:
    index: int  # where its edge sits in the output
    before: bool  # the line's state before it (a line starts clear: the tube is empty between launches)
    t_first: int
    t_last: int
    end: bool  # the line's state after it


@dataclass
class LaunchWindow:
    """Gathers the edges of one launch: open at the first edge, closed window_s later."""

    window_s: float = 0.5
    _edges: list[GateEdge] = field(default_factory=list)
    _opened: float | None = None

    def add(self, edges: Iterable[GateEdge], now_s: float) -> None:
        new = list(edges)
        if new and self._opened is None:
            self._opened = now_s
        self._edges += new

    @property
    def open(self) -> bool:
        return self._opened is not None

    def close_if_due(self, now_s: float) -> list[GateEdge] | None:
        """The launch's edges once the window has passed (and a fresh window), else None."""
        if self._opened is None or now_s - self._opened < self.window_s:
            return None
        out, self._edges, self._opened = self._edges, [], None
        return out


def leading_edges(edges: Sequence[GateEdge]) -> list[GateEdge]:
    """Only the beam breaks (the bot's front). For gates whose trailing edges cannot be trusted (a
    beam that recovers slowly, a bot surface that leaks light): one interval instead of two, a
    sqrt(2) larger jitter term, no dependence on the bot's diameter."""
    return [e for e in edges if e.beam_broken]
