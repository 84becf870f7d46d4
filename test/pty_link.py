"""A pseudo-terminal pair so a real pyserial driver talks to a byte-exact device emulator.

The driver opens `link.port` (the slave tty) with pyserial; the test (or an emulator) plays the
device on the master side: read what the driver sent, write replies, garbage, or hang up.
"""

from __future__ import annotations

import contextlib
import os
import select
import termios
import time
import tty


class PtyLink:
    def __init__(self) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line discipline: bytes pass unchanged
        attrs = termios.tcgetattr(self._slave)
        attrs[3] &= ~termios.ECHO
        termios.tcsetattr(self._slave, termios.TCSANOW, attrs)
        self.port = os.ttyname(self._slave)

    def write(self, data: bytes) -> None:
        """Device -> driver."""
        os.write(self.master, data)

    def read(self, n: int, timeout_s: float = 2.0) -> bytes:
        """Driver -> device: up to n bytes, waiting at most timeout_s for them all."""
        out = b""
        deadline = time.monotonic() + timeout_s
        while len(out) < n:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            ready, _, _ = select.select([self.master], [], [], remaining)
            if ready:
                out += os.read(self.master, n - len(out))
        return out

    def close(self) -> None:
        """Hang up: the driver sees the device disappear."""
        for fd in (self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)
