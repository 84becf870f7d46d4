"""Pure rangefinder logic behind rangefinder_node: the optional median filter, the `measure`
average of N valid readings, and the health numbers (rate, bad frames, lost signal, gaps).

No rclpy; time is passed in. Only `Reading` events count as ranges: lost signal, out-of-range
numbers, NaN and corrupt lines are counted by kind and never averaged or published.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass, field

import numpy as np

from speer_launcher.drivers.sf11.parser import BadFrame, Event, LostSignal, OutOfRange, Reading


class MedianFilter:
    """Median of the last `window` valid readings (window 1: no filtering). It emits only once
    the window is full, so a filtered value never mixes in readings from before a reset."""

    def __init__(self, window: int) -> None:
        if window < 1 or window % 2 == 0:
            raise ValueError(f"median window must be an odd number >= 1, got {window}")
        self.window = window
        self._buf: deque[float] = deque(maxlen=window)

    def reset(self) -> None:
        self._buf.clear()

    def push(self, value: float) -> float | None:
        self._buf.append(value)
        if len(self._buf) < self.window:
            return None
        return float(np.median(np.fromiter(self._buf, float)))


def valid_range(value: float, min_range_m: float, max_range_m: float) -> bool:
    return math.isfinite(value) and min_range_m <= value <= max_range_m


@dataclass(frozen=True)
class MeasureResult:
    success: bool
    message: str
    mean_m: float = math.nan
    stddev_m: float = math.nan
    count: int = 0
    rejected: int = 0


@dataclass
class Measurement:
    """Average `samples` valid readings arriving before `deadline_s`. expected_range_m > 0: a mean
    shorter than it by more than tolerance_m means the beam stops short of the site (blocked)."""

    samples: int
    deadline_s: float
    expected_range_m: float = 0.0
    tolerance_m: float = 1.0
    values: list[float] = field(default_factory=list)
    rejected: Counter[str] = field(default_factory=Counter)

    def add(self, event: Event, value_m: float | None = None) -> None:
        """value_m: the (filtered) reading when the event is a Reading."""
        if isinstance(event, Reading) and value_m is not None:
            self.values.append(value_m)
        elif isinstance(event, LostSignal):
            self.rejected["lost_signal"] += 1
        elif isinstance(event, OutOfRange):
            self.rejected["out_of_range"] += 1
        elif isinstance(event, BadFrame):
            self.rejected["bad_frame"] += 1

    def result(self, now_s: float) -> MeasureResult | None:
        """None while still collecting."""
        n_rej = sum(self.rejected.values())
        if len(self.values) < self.samples and now_s < self.deadline_s:
            return None
        if len(self.values) < self.samples:
            why = ", ".join(f"{k} {v}" for k, v in sorted(self.rejected.items())) or "no readings arrived"
            return MeasureResult(
                False, f"timeout: {len(self.values)} of {self.samples} valid readings ({why})",
                count=len(self.values), rejected=n_rej,
            )
        a = np.asarray(self.values[: self.samples])
        mean, std = float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0
        if self.expected_range_m > 0.0 and mean < self.expected_range_m - self.tolerance_m:
            return MeasureResult(
                False,
                f"blocked: the beam stops at {mean:.2f} m, {self.expected_range_m - mean:.2f} m short of the site "
                f"expected at {self.expected_range_m:.2f} m (site out of the rangefinder's sight)",
                mean, std, int(a.size), n_rej,
            )
        return MeasureResult(True, "ok", mean, std, int(a.size), n_rej)


@dataclass
class RangeHealth:
    """Counts for /diagnostics; a gap is `gap_periods` device periods without a valid reading."""

    period_s: float
    gap_periods: float = 3.0
    valid: int = 0
    lost_signal: int = 0
    out_of_range: int = 0
    bad_frames: int = 0
    gaps: int = 0
    last_valid_s: float | None = None
    in_gap: bool = False
    _times: deque[float] = field(default_factory=lambda: deque(maxlen=50))

    def update(self, now_s: float, event: Event | None = None) -> None:
        if isinstance(event, Reading):
            self.valid += 1
            self.last_valid_s = now_s
            self.in_gap = False
            self._times.append(now_s)
        elif isinstance(event, LostSignal):
            self.lost_signal += 1
        elif isinstance(event, OutOfRange):
            self.out_of_range += 1
        elif isinstance(event, BadFrame):
            self.bad_frames += 1
        if (
            not self.in_gap
            and self.last_valid_s is not None
            and now_s - self.last_valid_s > self.gap_periods * self.period_s
        ):
            self.in_gap = True
            self.gaps += 1

    def rate_hz(self, now_s: float) -> float:
        """Valid readings per second over the last 50 (0 when stale)."""
        if len(self._times) < 2 or (self.last_valid_s is not None and now_s - self.last_valid_s > 1.0):
            return 0.0
        span = self._times[-1] - self._times[0]
        return (len(self._times) - 1) / span if span > 0 else 0.0
