"""Map the bot's sample stamps onto the launcher's clock, from the packets' arrival times alone.

Why: the spin loop must judge each gyro sample by when it was *measured* (a sample measured before a
wheel correction settled says nothing about the new setpoint), but the bot's clock is its own (the
Pi Zero's monotonic clock, or sim time) and the LTE/Wi-Fi link delays packets by a variable and
bursty amount. Timing samples by their arrival mixes the two. A packet's arrival minus its bot stamp
is the clock offset plus that packet's latency, and latency is never negative, so the smallest
difference over a recent window is the offset plus the link's minimum latency: the classic
minimum-delay filter (as in NTP's clock filter and PTP's servo). A sample mapped with it lands at
most the minimum latency after it was measured, and a latency burst never moves the map. The window
slides so the crystal drift of two clocks (tens of ppm) cannot accumulate; a stamp that jumps back
(the bot rebooted) resets it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field


@dataclass
class ClockMap:
    """Offset (local - bot) from the minimum of arrival - stamp over the last `window_s` of arrivals."""

    window_s: float = 10.0
    reset_on_backward_s: float = 1.0  # a bot stamp this far behind the newest: the bot's clock restarted
    _obs: deque[tuple[float, float]] = field(default_factory=deque)  # (arrival, arrival - stamp), offsets rising
    _newest_stamp: float = -math.inf
    resets: int = 0

    def observe(self, bot_stamp_s: float, arrival_s: float) -> None:
        """One packet: its bot stamp and its arrival on the local clock (both seconds)."""
        if not (math.isfinite(bot_stamp_s) and math.isfinite(arrival_s)):
            return
        if bot_stamp_s < self._newest_stamp - self.reset_on_backward_s:
            self.reset()
            self.resets += 1
        self._newest_stamp = max(self._newest_stamp, bot_stamp_s)
        d = arrival_s - bot_stamp_s
        # a monotone deque: entries with a larger offset than the new one can never be the minimum again
        while self._obs and self._obs[-1][1] >= d:
            self._obs.pop()
        self._obs.append((arrival_s, d))
        while self._obs and self._obs[0][0] < arrival_s - self.window_s:
            self._obs.popleft()

    def reset(self) -> None:
        """Forget every observation (another bot, or this one rebooted)."""
        self._obs.clear()
        self._newest_stamp = -math.inf

    @property
    def valid(self) -> bool:
        return bool(self._obs)

    @property
    def offset_s(self) -> float:
        """local - bot (s), including the link's minimum latency; NaN before the first packet."""
        return self._obs[0][1] if self._obs else math.nan

    def to_local(self, bot_stamp_s: float) -> float:
        """The local time a bot stamp maps to (NaN before the first packet)."""
        return bot_stamp_s + self.offset_s
