"""`tic_serial`: a Pololu Tic on a serial line (pyserial), Pololu protocol with a device number.

The driver only schedules I/O; bytes come from protocol.py. Each status read is three Get
Variable requests (state/flags/errors, position/velocity, and the encoder when fitted), each
preceded by an input flush so a stale or garbage byte never shifts the next answer. A short
answer is a timeout; an implausible one (protocol.check_plausible) is retried once, then
reported. A device that vanished (hang-up, unplugged adapter) closes the port; the next call
after `reconnect_interval_s` reopens it, so the node recovers without a restart. Every failure
is a retriable BackendError and is counted in `counters` for /diagnostics.
"""

from __future__ import annotations

import contextlib
import termios
import time
from collections import Counter
from collections.abc import Callable

import serial

from speer_common.errors import BackendError
from speer_launcher.drivers.tic import protocol as p
from speer_launcher.drivers.tic.protocol import Block, Cmd, TicStatus

# what a vanished tty raises: pyserial's own error, the OS's, and termios' (tcflush on a hung-up pty)
IO_ERRORS = (OSError, serial.SerialException, termios.error)


class TicSerial:
    def __init__(
        self,
        port: str,
        baud: int = p.DEFAULT_BAUD,
        device: int = p.DEFAULT_DEVICE,
        read_timeout_s: float = 0.1,
        reconnect_interval_s: float = 0.5,
        encoder: bool = False,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self.port, self.baud, self.device = port, int(baud), int(device)
        self.read_timeout_s = float(read_timeout_s)
        self.reconnect_interval_s = float(reconnect_interval_s)
        self.encoder = encoder
        self.max_speed_units = p.MAX_SPEED_UNITS  # unknown until set: the Tic's ceiling
        self._speed_set = False
        self.counters: Counter[str] = Counter()
        self._ser: serial.Serial | None = None
        self._last_open_attempt = -float("inf")
        self._monotonic = monotonic

    # --- lifecycle ---------------------------------------------------------------------------
    def configure(self) -> None:
        """Open the port and read the status once (no motion)."""
        self._open()
        self.read_status()

    def close(self) -> None:
        if self._ser is not None:
            with contextlib.suppress(*IO_ERRORS):  # already gone: nothing to release
                self._ser.close()
            self._ser = None

    @property
    def connected(self) -> bool:
        return self._ser is not None

    def _open(self) -> serial.Serial:
        if self._ser is not None:
            return self._ser
        now = self._monotonic()
        if now - self._last_open_attempt < self.reconnect_interval_s:
            raise BackendError(f"Tic on {self.port}: not connected (retrying)", retriable=True)
        self._last_open_attempt = now
        try:
            self._ser = serial.Serial(self.port, self.baud, timeout=self.read_timeout_s,
                                      write_timeout=self.read_timeout_s)
        except IO_ERRORS as exc:
            self.counters["open_failures"] += 1
            raise BackendError(f"Tic on {self.port}: cannot open: {exc}", retriable=True) from exc
        self.counters["opens"] += 1
        return self._ser

    def _lost(self, what: str, exc: Exception) -> BackendError:
        self.counters["device_lost"] += 1
        self.close()
        return BackendError(f"Tic on {self.port}: {what}: {exc}", retriable=True)

    # --- I/O ---------------------------------------------------------------------------------
    def _write(self, data: bytes) -> None:
        ser = self._open()
        try:
            ser.write(data)
            ser.flush()
        except IO_ERRORS as exc:
            raise self._lost("write failed", exc) from exc

    def _read_block(self, block: Block) -> bytes:
        ser = self._open()
        try:
            ser.reset_input_buffer()
            ser.write(p.encode_get_variable(block.offset, block.length, self.device))
            ser.flush()
            data = bytes(ser.read(block.length))
        except IO_ERRORS as exc:
            raise self._lost("read failed", exc) from exc
        if len(data) != block.length:
            self.counters["timeouts"] += 1
            raise BackendError(
                f"Tic on {self.port}: no answer to Get Variable 0x{block.offset:02x} "
                f"({len(data)}/{block.length} bytes in {self.read_timeout_s:g} s)",
                retriable=True,
            )
        return data

    def _read_once(self) -> TicStatus:
        status = self._read_block(p.STATUS_BLOCK)
        motion = self._read_block(p.MOTION_BLOCK)
        enc = self._read_block(p.ENCODER_BLOCK) if self.encoder else None
        return p.decode_status(status, motion, enc)

    def read_status(self) -> TicStatus:
        reason = ""
        for _ in range(2):
            s = self._read_once()
            why = p.check_plausible(s, self.max_speed_units)
            if why is None:
                return s
            self.counters["garbage_replies"] += 1
            reason = why
        raise BackendError(f"Tic on {self.port}: garbage replies ({reason})", retriable=True)

    # --- commands ----------------------------------------------------------------------------
    def _quick(self, cmd: Cmd) -> None:
        self._write(p.encode_quick(cmd, self.device))

    def energize(self) -> None:
        self._quick(Cmd.ENERGIZE)

    def deenergize(self) -> None:
        self._quick(Cmd.DEENERGIZE)

    def exit_safe_start(self) -> None:
        self._quick(Cmd.EXIT_SAFE_START)

    def reset_command_timeout(self) -> None:
        self._quick(Cmd.RESET_COMMAND_TIMEOUT)

    def clear_driver_error(self) -> None:
        self._quick(Cmd.CLEAR_DRIVER_ERROR)

    def halt_and_hold(self) -> None:
        self._quick(Cmd.HALT_AND_HOLD)

    def set_target_position(self, microsteps: int) -> None:
        self._write(p.encode_32bit(Cmd.SET_TARGET_POSITION, int(microsteps), self.device))

    def halt_and_set_position(self, microsteps: int) -> None:
        self._write(p.encode_32bit(Cmd.HALT_AND_SET_POSITION, int(microsteps), self.device))

    def go_home(self, forward: bool) -> None:
        self._write(p.encode_7bit(Cmd.GO_HOME, 1 if forward else 0, self.device))

    def set_max_speed(self, steps_per_s: float) -> None:
        units = p.speed_units(steps_per_s)
        self._write(p.encode_32bit(Cmd.SET_MAX_SPEED, units, self.device))
        # the fastest speed ever set bounds a plausible reply: after a speed cut the Tic
        # decelerates, so its velocity may briefly exceed the new limit
        self.max_speed_units = units if not self._speed_set else max(self.max_speed_units, units)
        self._speed_set = True

    def set_max_accel(self, steps_per_s2: float) -> None:
        units = p.accel_units(steps_per_s2)
        self._write(p.encode_32bit(Cmd.SET_MAX_ACCEL, units, self.device))
        self._write(p.encode_32bit(Cmd.SET_MAX_DECEL, units, self.device))
