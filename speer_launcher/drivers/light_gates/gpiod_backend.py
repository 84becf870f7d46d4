"""`gpiod`: the two light gates on GPIO lines, edge events with kernel timestamps (libgpiod v2).

`gpiod.request_lines` with both-edge detection and the REALTIME event clock, so a timestamp is
directly a ROS (system) time; a reader thread waits on the request (wait_edge_events with a
timeout, so stopping is prompt) and queues the events, and the node drains the queue from a timer:
the executor never blocks on the GPIO. Gaps in a line's sequence numbers count edges the kernel
dropped (its event buffer overflowed: the older events go first).
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from datetime import timedelta
from typing import Any

from speer_common.errors import BackendError
from speer_common.exit_speed.light_gate import GateEdge

BEAM_BROKEN_EDGES = ("falling", "rising")


class GpiodGates:
    def __init__(self, chip: str, lines: tuple[int, int], beam_broken_edge: str = "falling",
                 request_lines: Callable[..., Any] | None = None) -> None:
        if beam_broken_edge not in BEAM_BROKEN_EDGES:
            raise ValueError(f"beam_broken_edge {beam_broken_edge!r} is not one of {', '.join(BEAM_BROKEN_EDGES)}")
        if len(set(lines)) != 2:
            raise ValueError(f"two distinct lines needed, got {lines}")
        self.chip, self.lines, self.beam_broken_edge = chip, tuple(lines), beam_broken_edge
        self._request_lines = request_lines
        self._req: Any = None
        self._queue: queue.Queue[GateEdge] = queue.Queue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._seq: dict[int, int] = {}
        self.dropped = 0
        self.error = ""

    def configure(self) -> None:
        import gpiod
        from gpiod.line import Bias, Clock, Edge

        request = self._request_lines or gpiod.request_lines
        settings = gpiod.LineSettings(edge_detection=Edge.BOTH, bias=Bias.PULL_UP, event_clock=Clock.REALTIME)
        try:
            self._req = request(self.chip, consumer="speer-light-gates", config={self.lines: settings})
        except (OSError, ValueError) as exc:
            raise BackendError(f"light gates on {self.chip} lines {self.lines}: {exc}", retriable=False) from exc
        self._thread = threading.Thread(target=self._run, name="light-gates", daemon=True)
        self._thread.start()

    def _convert(self, ev: Any) -> GateEdge:
        from gpiod import EdgeEvent

        falling = ev.event_type == EdgeEvent.Type.FALLING_EDGE
        broken = falling if self.beam_broken_edge == "falling" else not falling
        last = self._seq.get(ev.line_offset)
        if last is not None and ev.line_seqno > last + 1:
            self.dropped += ev.line_seqno - last - 1
        self._seq[ev.line_offset] = ev.line_seqno
        return GateEdge(self.lines.index(ev.line_offset), broken, int(ev.timestamp_ns))

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                if self._req.wait_edge_events(timedelta(seconds=0.1)):
                    for ev in self._req.read_edge_events():
                        self._queue.put(self._convert(ev))
            except OSError as exc:  # the chip went away: report it, stop reading
                self.error = f"light gates: {exc}"
                return

    def poll(self) -> list[GateEdge]:
        out: list[GateEdge] = []
        while True:
            try:
                out.append(self._queue.get_nowait())
            except queue.Empty:
                return out

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._req is not None:
            self._req.release()
            self._req = None
