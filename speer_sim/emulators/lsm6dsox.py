"""Register-level LSM6DSOX on a fake I2C bus (the smbus2.SMBus methods the driver uses).

An I2C device has no pty to sit behind, so the emulator is a bus object: `FakeLsm6dsoxBus` answers
read_byte_data / write_byte_data / read_i2c_block_data at the chip's address from a register file
(speer_bot/drivers/lsm6dsox/registers.py): WHO_AM_I, CTRL1_XL/CTRL2_G (ODR, full scale), CTRL3_C
(software reset, BDU, auto-increment), STATUS_REG, the output registers, and the FIFO in continuous
mode (gyro word then accel word per sample, tagged, 512 words, overflow flag, FIFO_STATUS1/2 word
count, reads from FIFO_DATA_OUT_TAG popping a word every 7 bytes and rolling over 0x7E -> 0x78).
Samples are made on a virtual clock (`clock`, seconds) at the ODR (times an `odr_error` factor, the
chip's oscillator), from a truth function source(t) -> (specific force (N, 3) m/s^2, rate (N, 3)
rad/s), clipped to the full scale and quantized to the LSB. Fault knobs: who_am_i, nack (every
transfer raises OSError), stuck (the output repeats the last sample), drop_reset (software reset
never completes).

By hand: `python -m speer_sim.emulators.lsm6dsox --seconds 0.1` runs the real driver against it
(a bot at rest spinning at 3.8 rad/s about z) and prints the samples as the bot-replay CSV.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import deque
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from speer_bot.drivers.lsm6dsox import registers as r

FloatArray = NDArray[np.float64]
Source = Callable[[FloatArray], tuple[FloatArray, FloatArray]]
ODR_BY_CODE = {code: hz for hz, code in r.ODR_CODES_HZ.items()}
ACCEL_FS_BY_BITS = {bits: g for g, (bits, _mg) in r.ACCEL_FS.items()}
GYRO_FS_BY_BITS = {bits: dps for dps, (bits, _m) in r.GYRO_FS.items()}


def at_rest(gravity_mps2: float = 9.80665, spin_radps: float = 0.0) -> Source:
    def src(t: FloatArray) -> tuple[FloatArray, FloatArray]:
        f = np.tile([0.0, 0.0, gravity_mps2], (t.size, 1))
        w = np.tile([0.0, 0.0, spin_radps], (t.size, 1))
        return f, w

    return src


class FakeLsm6dsoxBus:
    def __init__(
        self,
        source: Source,
        clock: Callable[[], float],
        address: int = r.ADDRESS,
        who_am_i: int = r.WHO_AM_I_LSM6DSOX,
        odr_error: float = 0.0,
    ) -> None:
        self.source, self.clock, self.address = source, clock, address
        self.who_am_i = who_am_i
        self.odr_error = odr_error
        self.nack = False
        self.stuck = False
        self.drop_reset = False
        self.transfers = 0
        self._reset_registers()

    def _reset_registers(self) -> None:
        self.regs = bytearray(256)
        self.regs[r.CTRL3_C] = r.CTRL3_IF_INC  # datasheet default
        self.fifo: deque[bytes] = deque()
        self.overflow = False
        self._started_t = math.nan  # virtual time the ODR was set (samples made from here)
        self._made = 0
        self._last: tuple[list[int], list[int]] = ([0, 0, 0], [0, 0, 0])

    # --- the chip ---------------------------------------------------------------------------------
    def _odr(self) -> float:
        return ODR_BY_CODE.get(self.regs[r.CTRL1_XL] >> 4, 0.0)

    def _advance(self) -> None:
        """Make every sample due by now: output registers, STATUS_REG, FIFO words."""
        odr = self._odr()
        if odr <= 0.0 or not math.isfinite(self._started_t):
            return
        rate = odr * (1.0 + self.odr_error)
        due = math.floor((self.clock() - self._started_t) * rate)
        if due <= self._made:
            return
        k = np.arange(self._made, due)
        self._made = due
        t = self._started_t + (k + 1) / rate
        f, w = self.source(t)
        a_fs = ACCEL_FS_BY_BITS[(self.regs[r.CTRL1_XL] >> 2) & 0x3]
        g_fs = GYRO_FS_BY_BITS[(self.regs[r.CTRL2_G] >> 2) & 0x3]
        ac = np.clip(np.round(f / r.accel_lsb_mps2(a_fs)), -32768, 32767).astype(int)
        gc = np.clip(np.round(w / r.gyro_lsb_radps(g_fs)), -32768, 32767).astype(int)
        fifo_on = (self.regs[r.FIFO_CTRL4] & 0x7) == r.FIFO_MODE_CONTINUOUS
        for j in range(k.size):
            if self.stuck:
                gv, av = self._last
            else:
                gv, av = [int(x) for x in gc[j]], [int(x) for x in ac[j]]
            self._last = (gv, av)
            if fifo_on:
                for tag, v in ((r.TAG_GYRO, gv), (r.TAG_ACCEL, av)):
                    if len(self.fifo) >= r.FIFO_WORDS:
                        self.fifo.popleft()  # continuous mode: the oldest is overwritten
                        self.overflow = True
                    self.fifo.append(bytes([tag << 3]) + b"".join(x.to_bytes(2, "little", signed=True) for x in v))
        gv, av = self._last
        out = b"".join(x.to_bytes(2, "little", signed=True) for x in gv + av)
        self.regs[r.OUTX_L_G : r.OUTX_L_G + 12] = out
        self.regs[r.STATUS_REG] = 0x03

    def _read_reg(self, reg: int) -> int:
        if reg == r.WHO_AM_I:
            return self.who_am_i
        if reg == r.FIFO_STATUS1:
            self._advance()
            return len(self.fifo) & 0xFF
        if reg == r.FIFO_STATUS2:
            v = ((len(self.fifo) >> 8) & 0x03) | (r.FIFO_OVR if self.overflow else 0)
            self.overflow = False
            return v
        if reg == r.STATUS_REG:
            self._advance()
            v = self.regs[r.STATUS_REG]
            return v
        return self.regs[reg]

    def _write_reg(self, reg: int, value: int) -> None:
        if reg == r.CTRL3_C and value & r.CTRL3_SW_RESET:
            self._reset_registers()
            if self.drop_reset:
                self.regs[r.CTRL3_C] |= r.CTRL3_SW_RESET
            return
        self.regs[reg] = value & 0xFF
        if reg == r.CTRL1_XL:
            self._started_t = self.clock() if self._odr() > 0 else math.nan
            self._made = 0
        if reg == r.FIFO_CTRL4 and (value & 0x7) == r.FIFO_MODE_BYPASS:
            self.fifo.clear()

    # --- the bus (smbus2.SMBus methods) ----------------------------------------------------------
    def _check(self, addr: int) -> None:
        self.transfers += 1
        if self.nack or addr != self.address:
            raise OSError(121, "Remote I/O error")  # what smbus2 raises on a NACK

    def read_byte_data(self, i2c_addr: int, register: int) -> int:
        self._check(i2c_addr)
        return self._read_reg(register)

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None:
        self._check(i2c_addr)
        self._write_reg(register, value)

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int) -> list[int]:
        self._check(i2c_addr)
        if length > 32:
            raise OSError(22, "SMBus block reads are at most 32 bytes")
        if register == r.FIFO_DATA_OUT_TAG:
            out: list[int] = []
            while len(out) < length:
                word = self.fifo.popleft() if self.fifo else bytes(7)
                out.extend(word[: length - len(out)])
            return out
        self._advance()
        if not self.regs[r.CTRL3_C] & r.CTRL3_IF_INC:
            return [self._read_reg(register)] * length
        return [self._read_reg(register + i) for i in range(length)]

    def close(self) -> None:
        pass


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=0.05, help="virtual seconds to run (default 0.05)")
    ap.add_argument("--odr", type=float, default=1660.0, help="ODR in Hz (an LSM6DSOX code)")
    ap.add_argument("--spin", type=float, default=3.8, help="rad/s about body z")
    ap.add_argument("--who-am-i", type=lambda s: int(s, 0), default=r.WHO_AM_I_LSM6DSOX)
    a = ap.parse_args(argv)
    from speer_bot.drivers.lsm6dsox.driver import Lsm6dsox
    from speer_common.errors import BackendError

    now = [0.0]
    bus = FakeLsm6dsoxBus(at_rest(spin_radps=a.spin), lambda: now[0], who_am_i=a.who_am_i)
    dev = Lsm6dsox(bus, odr_hz=a.odr, clock=lambda: now[0])
    try:
        dev.configure()
    except BackendError as exc:
        print(f"lsm6dsox: {exc}", file=sys.stderr)
        return 2
    print("t_s,ax,ay,az,gx,gy,gz")
    while now[0] < a.seconds:
        now[0] += 0.01
        t, acc, gyr = dev.read()
        for i in range(t.size):
            print(f"{t[i]:.6f}," + ",".join(f"{v:.5g}" for v in (*acc[i], *gyr[i])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
