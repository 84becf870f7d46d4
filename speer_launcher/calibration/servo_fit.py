"""A servo's angle table from measured (pulse, angle) pairs (pure): the aim node's
`<servo>_cal_angle_rad` / `<servo>_cal_pulse_s`, which it interpolates linearly and refuses outside;
for the latch, which the aim node holds at one of two pulses, those two pulses (latch_pulses).

Each commanded pulse may be measured several times (an inclinometer on the tube, approached from
both sides): the table's point is the mean angle at that pulse, the spread at it is the servo's
repeatability and hysteresis. The table must be strictly monotonic in angle (a pulse that measures
below the one before is backlash or a misread: refused, naming both); the residual of a straight
line through it says how far from linear the linkage is.

CSV (a header row, units in the names): pulse_us, angle_deg, and optionally note. At most MAX_ROWS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from speer_common.plan import InputError
from speer_launcher.calibration import csv_rows

FloatArray = NDArray[np.float64]
REQUIRED = ("pulse_us", "angle_deg")
MIN_POINTS = 3
MAX_ROWS = 10_000
MAX_FILE_BYTES = 1024 * 1024
PULSE_RANGE_US = (500.0, 2500.0)  # the Maestro's hobby-servo range


@dataclass(frozen=True)
class ServoTable:
    pulse_s: FloatArray  # strictly increasing in angle order
    angle_rad: FloatArray
    repeat_sigma_rad: float  # pooled standard deviation of repeated measurements (NaN: none repeated)
    worst_spread_rad: float  # the largest max-min at one pulse (hysteresis shows here)
    linear_residual_rad: float  # max |angle - straight line| over the table
    rows: int


def read_pairs(path: str | Path) -> tuple[FloatArray, FloatArray]:
    pulses, angles = [], []
    for line, row in csv_rows.rows(path, REQUIRED, ("note",), max_rows=MAX_ROWS, max_bytes=MAX_FILE_BYTES,
                                   what="a servo table"):
        us, deg = csv_rows.cell(row, "pulse_us", line), csv_rows.cell(row, "angle_deg", line)
        if not PULSE_RANGE_US[0] <= us <= PULSE_RANGE_US[1]:
            raise InputError(f"line {line}: pulse_us {us} outside the servo range {PULSE_RANGE_US} us")
        if not -180.0 <= deg <= 180.0:
            raise InputError(f"line {line}: angle_deg {deg} outside [-180, 180]")
        pulses.append(us)
        angles.append(deg)
    return np.array(pulses), np.array(angles)


def fit(pulse_us: FloatArray, angle_deg: FloatArray) -> ServoTable:
    uniq = np.unique(pulse_us)
    if uniq.size < MIN_POINTS:
        raise InputError(f"{uniq.size} distinct pulse(s); a table needs at least {MIN_POINTS}")
    mean = np.array([float(np.mean(angle_deg[pulse_us == u])) for u in uniq])
    order = np.argsort(mean)
    pu, an = uniq[order], mean[order]
    d_pulse = np.diff(pu)
    if not (np.all(d_pulse > 0) or np.all(d_pulse < 0)):
        k = int(np.argmax(np.sign(d_pulse) != np.sign(d_pulse[0]))) + 1
        raise InputError(f"the angle is not monotonic in the pulse: {pu[k - 1]:g} us reads {an[k - 1]:.2f} deg "
                         f"but {pu[k]:g} us reads {an[k]:.2f} deg (backlash or a misread: measure again)")
    if np.any(np.diff(an) <= 0):
        raise InputError("two pulses read the same mean angle: the table needs strictly increasing angles")
    devs, spreads = [], [0.0]
    for u in uniq:
        a = angle_deg[pulse_us == u]
        if a.size > 1:
            devs.extend(list(a - a.mean()))
            spreads.append(float(np.ptp(a)))
    dof = len(devs) - sum(1 for u in uniq if np.count_nonzero(pulse_us == u) > 1)
    sigma = math.sqrt(float(np.sum(np.square(devs))) / dof) if dof > 0 else math.nan
    line = np.polyfit(pu, an, 1)
    resid = float(np.max(np.abs(an - np.polyval(line, pu))))
    return ServoTable(pu * 1e-6, np.radians(an), math.radians(sigma) if math.isfinite(sigma) else math.nan,
                      math.radians(max(spreads)), math.radians(resid), int(pulse_us.size))


def patch_yaml(t: ServoTable, servo: str, source: str) -> str:
    ang = ", ".join(f"{a:.5f}" for a in t.angle_rad)
    pul = ", ".join(f"{p:.6f}" for p in t.pulse_s)
    rep = (f"{math.degrees(t.repeat_sigma_rad):.2f} deg" if math.isfinite(t.repeat_sigma_rad) else "not measured")
    return (f"# speer calibrate servo {servo}: {t.rows} measurements from {source}\n"
            f"# review, then copy into config/aim.yaml (aim.ros__parameters); repeatability {rep}, worst spread at one "
            f"pulse {math.degrees(t.worst_spread_rad):.2f} deg,\n# largest departure from a straight line "
            f"{math.degrees(t.linear_residual_rad):.2f} deg\n"
            f"aim:\n  ros__parameters:\n    {servo}_cal_angle_rad: [{ang}]\n    {servo}_cal_pulse_s: [{pul}]\n")


def pulse_at(t: ServoTable, angle_rad: float) -> float:
    """The table's pulse for an angle inside it (linear between its points, as the aim node reads
    it); InputError outside the measured span (the table is not extrapolated)."""
    lo, hi = float(t.angle_rad[0]), float(t.angle_rad[-1])
    if not (math.isfinite(angle_rad) and lo <= angle_rad <= hi):
        raise InputError(f"angle {math.degrees(angle_rad):.2f} deg outside the measured {math.degrees(lo):.2f}.."
                         f"{math.degrees(hi):.2f} deg: measure the servo over it")
    return float(np.interp(angle_rad, t.angle_rad, t.pulse_s))


def latch_pulses(t: ServoTable, closed_rad: float, open_rad: float) -> tuple[float, float]:
    """The latch's two pulses (the aim node holds the latch at one of them, it has no table): the
    pulses of the mechanism's closed and open angles on the measured table."""
    closed, opened = pulse_at(t, closed_rad), pulse_at(t, open_rad)
    if abs(closed - opened) < 50e-6:
        raise InputError(f"closed and open are {abs(closed - opened) * 1e6:.0f} us apart: the latch would barely move")
    return closed, opened


def latch_patch_yaml(t: ServoTable, closed_rad: float, open_rad: float, pulses_s: tuple[float, float],
                     source: str) -> str:
    closed, opened = pulses_s
    return (f"# speer calibrate servo latch: {t.rows} measurements from {source}\n"
            f"# review, then copy into config/aim.yaml (aim.ros__parameters): closed at "
            f"{math.degrees(closed_rad):.2f} deg, open at {math.degrees(open_rad):.2f} deg on the measured table\n"
            f"aim:\n  ros__parameters:\n    latch_closed_pulse_s: {closed:.6f}\n    latch_open_pulse_s: {opened:.6f}\n")
