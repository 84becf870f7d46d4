"""Incremental parser of the LightWare SF11/C ASCII serial output (HARDWARE.md).

The device prints one reading per line in metres with two decimals: `98.67\\r\\n` (continuous output
as shipped, or the reply to a legacy `d` trigger), or `?LD 98.67\\r\\n` (reply to `?LD\\r\\n`). Lost
signal is reported as 130.00 m (configurable on the device), and ArduPilot also treats 160, 230 and
250 m above the configured max as lost signal; some firmware gives -1.00. Fed arbitrary byte chunks
(PX4's lightware_laser_test feeds one character at a time): a reading is only ever produced from a
whole line that is exactly a reading, so garbage, a line cut by a reconnect or an overlong line
becomes a BadFrame, never a number.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

MIN_RANGE_M = 0.2
MAX_RANGE_M = 120.0
LOST_SIGNAL_VALUES_M = (130.0, 160.0, 230.0, 250.0, -1.0)
MAX_LINE_BYTES = 24  # `?LD 130.00` is 10: anything much longer is not a reading
_LINE = re.compile(rb"^(?:\?LD )?(-?\d{1,3}\.\d{2})$")


@dataclass(frozen=True)
class Reading:
    range_m: float


@dataclass(frozen=True)
class LostSignal:
    value_m: float


@dataclass(frozen=True)
class OutOfRange:
    value_m: float  # a well-formed number outside min..max that is not a lost-signal code


@dataclass(frozen=True)
class BadFrame:
    reason: str
    raw: bytes


Event = Reading | LostSignal | OutOfRange | BadFrame


class SF11Parser:
    """Feed bytes, get events. `reset()` drops a partial line (after a reconnect)."""

    def __init__(self, min_range_m: float = MIN_RANGE_M, max_range_m: float = MAX_RANGE_M) -> None:
        if not 0.0 <= min_range_m < max_range_m:
            raise ValueError(f"min_range_m {min_range_m} must be >= 0 and < max_range_m {max_range_m}")
        self.min_range_m = min_range_m
        self.max_range_m = max_range_m
        self._buf = bytearray()
        self._overflow = False

    def reset(self) -> None:
        self._buf.clear()
        self._overflow = False

    def feed(self, chunk: bytes) -> list[Event]:
        pieces = bytes(chunk).split(b"\n")
        out = [self._end_line(piece) for piece in pieces[:-1]]
        self._append(pieces[-1])
        return out

    def _append(self, data: bytes) -> None:
        if self._overflow:
            return
        self._buf += data
        if len(self._buf) > MAX_LINE_BYTES:
            self._overflow = True
            self._buf = self._buf[:MAX_LINE_BYTES]

    def _end_line(self, piece: bytes) -> Event:
        self._append(piece)
        line, overflow = bytes(self._buf), self._overflow
        self.reset()
        if overflow:
            return BadFrame("line too long", line)
        if line.endswith(b"\r"):
            line = line[:-1]
        m = _LINE.match(line)
        if m is None:
            return BadFrame("not a reading", line)
        value = float(m.group(1))
        if any(abs(value - v) < 1e-9 for v in LOST_SIGNAL_VALUES_M) and not (
            self.min_range_m <= value <= self.max_range_m
        ):
            return LostSignal(value)
        if not (math.isfinite(value) and self.min_range_m <= value <= self.max_range_m):
            return OutOfRange(value)
        return Reading(value)
