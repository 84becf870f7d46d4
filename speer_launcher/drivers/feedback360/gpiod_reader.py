"""Feedback 360 edges from GPIO lines through libgpiod v2 (`gpiod`), kernel-timestamped.

Both edges of each wheel's feedback line, CLOCK_MONOTONIC timestamps taken in the interrupt,
read without blocking at the control rate. A gap in a line's sequence numbers means the kernel's
event buffer overflowed and dropped edges: the wheel's decoder is told to resynchronise
(`dropped` counts them). Opening the lines moves nothing.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from typing import Any

from speer_common.errors import BackendError

EdgeLists = tuple[list[tuple[int, bool]], ...]


class GpiodEdgeReader:
    def __init__(
        self,
        chip: str,
        lines: Sequence[int],
        *,
        event_buffer_size: int = 2048,
        request_lines: Callable[..., Any] | None = None,
    ) -> None:
        self.chip, self.lines = chip, [int(x) for x in lines]
        self.event_buffer_size = event_buffer_size
        self._request_lines = request_lines
        self._req: Any = None
        self._last_seqno: dict[int, int] = {}
        self.dropped = [0] * len(self.lines)
        self.resync = [False] * len(self.lines)

    def configure(self) -> None:
        import gpiod
        from gpiod.line import Clock, Edge

        request = self._request_lines or gpiod.request_lines
        settings = gpiod.LineSettings(edge_detection=Edge.BOTH, event_clock=Clock.MONOTONIC)
        try:
            self._req = request(
                self.chip,
                consumer="speer_spin_feedback",
                config={tuple(self.lines): settings},
                event_buffer_size=self.event_buffer_size,
            )
        except (OSError, ValueError) as exc:
            raise BackendError(f"gpiod: cannot request lines {self.lines} on {self.chip}: {exc}") from exc

    def read(self) -> EdgeLists:
        """Every edge since the last read, per line, in timestamp order."""
        from gpiod.edge_event import EdgeEvent

        if self._req is None:
            raise BackendError("gpiod reader not configured")
        out: EdgeLists = tuple([] for _ in self.lines)
        try:
            while self._req.wait_edge_events(0):
                for ev in self._req.read_edge_events():
                    idx = self.lines.index(ev.line_offset)
                    last = self._last_seqno.get(ev.line_offset)
                    if last is not None and ev.line_seqno != last + 1:
                        self.dropped[idx] += ev.line_seqno - last - 1
                        self.resync[idx] = True
                    self._last_seqno[ev.line_offset] = ev.line_seqno
                    out[idx].append((int(ev.timestamp_ns), ev.event_type == EdgeEvent.Type.RISING_EDGE))
        except OSError as exc:
            raise BackendError(f"gpiod: reading edges on {self.chip} failed: {exc}") from exc
        return out

    def close(self) -> None:
        if self._req is not None:
            with contextlib.suppress(OSError):  # already gone
                self._req.release()
            self._req = None
