"""A solid motor's thrust curve sampled for integration, with propellant mass flow.

The RASP `.eng` file is data; this module reads it with its own strict reader (or takes points from
any parser) and integrates thrust and mass with its own code. Mass flow follows the usual RASP
convention: propellant is consumed in proportion to the impulse delivered so far.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class MotorFileError(ValueError):
    """A motor file does not parse: message names the file, the line and the reason."""


@dataclass(frozen=True)
class ThrustCurve:
    """Piecewise-linear thrust T(tau) over time since ignition, with (0, 0) as first point."""

    name: str
    times_s: FloatArray  # strictly increasing, starts at 0, ends at burn time
    thrust_n: FloatArray  # same length, last is 0
    propellant_kg: float
    total_kg: float

    def __post_init__(self) -> None:
        t, f = self.times_s, self.thrust_n
        if t.ndim != 1 or t.shape != f.shape or t.size < 2:
            raise ValueError("thrust curve needs matching 1-D time and thrust arrays (>= 2 points)")
        if t[0] != 0.0 or np.any(np.diff(t) <= 0.0):
            raise ValueError("thrust curve times must start at 0 and increase strictly")
        if np.any(f < 0.0) or not np.all(np.isfinite(f)):
            raise ValueError("thrust values must be finite and >= 0")
        if not 0.0 <= self.propellant_kg <= self.total_kg:
            raise ValueError("propellant mass must be within [0, total mass]")
        # cumulative impulse at the knots (trapezoid = exact for piecewise-linear thrust)
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))])
        object.__setattr__(self, "_cum", cum)

    @property
    def burn_time_s(self) -> float:
        return float(self.times_s[-1])

    @property
    def total_impulse_ns(self) -> float:
        return float(self._cum[-1])  # type: ignore[attr-defined]

    def thrust(self, tau: FloatArray | float) -> FloatArray:
        """Thrust (N) at time since ignition tau (zero before ignition and after burn-out)."""
        tau_a = np.asarray(tau, dtype=float)
        return np.interp(tau_a, self.times_s, self.thrust_n, left=0.0, right=0.0)

    def impulse(self, tau: FloatArray | float) -> FloatArray:
        """Impulse delivered by time tau since ignition (exact integral of the linear pieces)."""
        tau_a = np.clip(np.asarray(tau, dtype=float), 0.0, self.burn_time_s)
        t, f, cum = self.times_s, self.thrust_n, self._cum  # type: ignore[attr-defined]
        i = np.clip(np.searchsorted(t, tau_a, side="right") - 1, 0, t.size - 2)
        dt = tau_a - t[i]
        slope = (f[i + 1] - f[i]) / (t[i + 1] - t[i])
        return cum[i] + f[i] * dt + 0.5 * slope * dt * dt

    def mass(self, tau: FloatArray | float, initial_mass_kg: float | FloatArray) -> FloatArray:
        """Vehicle mass at tau: propellant burnt in proportion to the impulse delivered."""
        frac = self.impulse(tau) / max(self.total_impulse_ns, 1e-12)
        return np.asarray(initial_mass_kg, dtype=float) - self.propellant_kg * frac

    def knots(self) -> FloatArray:
        return self.times_s.copy()


def parse_eng(text: str, source: str = "<string>") -> ThrustCurve:
    """Strict RASP reader: `;` comments, one 7-field header, then `time thrust` lines."""
    header: list[str] | None = None
    pts: list[tuple[float, float]] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split(";", 1)[0].strip()
        if not line:
            continue
        fields = line.split()
        if header is None:
            if len(fields) != 7:
                raise MotorFileError(f"{source}:{lineno}: header needs 7 fields, got {len(fields)}")
            header = fields
            continue
        if len(fields) != 2:
            raise MotorFileError(f"{source}:{lineno}: data line needs 'time thrust', got {line!r}")
        try:
            tt, ff = float(fields[0]), float(fields[1])
        except ValueError as exc:
            raise MotorFileError(f"{source}:{lineno}: not a number: {line!r}") from exc
        if not (math.isfinite(tt) and math.isfinite(ff)) or tt < 0 or ff < 0:
            raise MotorFileError(f"{source}:{lineno}: time and thrust must be finite and >= 0")
        if pts and tt <= pts[-1][0]:
            raise MotorFileError(f"{source}:{lineno}: times must increase ({tt} after {pts[-1][0]})")
        pts.append((tt, ff))
    if header is None:
        raise MotorFileError(f"{source}: no header line")
    if len(pts) < 2:
        raise MotorFileError(f"{source}: needs at least 2 thrust points")
    if pts[-1][1] != 0.0:
        raise MotorFileError(f"{source}: last point must have zero thrust (burn-out)")
    try:
        prop, total = float(header[4]), float(header[5])
    except ValueError as exc:
        raise MotorFileError(f"{source}: header masses are not numbers: {header[4:6]}") from exc
    if not 0.0 < prop <= total:
        raise MotorFileError(f"{source}: propellant mass {prop} must be in (0, total {total}]")
    if pts[0][0] == 0.0:
        pts = pts[1:] if pts[0][1] == 0.0 else pts
    t = np.array([0.0] + [p[0] for p in pts if p[0] > 0.0])
    f = np.array([0.0] + [p[1] for p in pts if p[0] > 0.0])
    return ThrustCurve(name=header[0], times_s=t, thrust_n=f, propellant_kg=prop, total_kg=total)


def load_eng(path: str | Path) -> ThrustCurve:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise MotorFileError(f"{p}: cannot read motor file: {exc.strerror}") from exc
    return parse_eng(text, source=str(p))


# The Estes D12 curve as printed in HARDWARE.md (NAR RASP data); used by tests and as a fallback
# when config/motors is not present.
D12_ENG = """; Estes D12 (HARDWARE.md)
D12 24 70 0-3-5-7 0.0211 0.0426 Estes
0.049 2.569
0.116 9.369
0.184 17.275
0.237 24.258
0.282 29.73
0.297 27.01
0.311 22.589
0.322 17.99
0.348 14.126
0.386 12.099
0.442 10.808
0.546 9.876
0.718 9.306
0.879 9.105
1.066 8.901
1.257 8.698
1.436 8.31
1.59 8.294
1.612 4.613
1.65 0.0
"""


def d12() -> ThrustCurve:
    return parse_eng(D12_ENG, source="D12 (built-in)")


def find_motor(name_or_path: str, motors_dir: str | Path) -> ThrustCurve:
    """Resolve `D12` / `Estes_D12` / a path to a curve: file name stem or header name match."""
    p = Path(name_or_path)
    if p.suffix == ".eng" or p.exists():
        return load_eng(p)
    d = Path(motors_dir)
    files = sorted(d.glob("*.eng")) if d.is_dir() else []
    key = name_or_path.lower()
    for f in files:
        stem = f.stem.lower()
        if stem == key or stem.endswith("_" + key):
            return load_eng(f)
    for f in files:
        try:
            c = load_eng(f)
        except MotorFileError:
            continue
        if c.name.lower() == key:
            return c
    if key == "d12":
        return d12()
    raise MotorFileError(f"motor {name_or_path!r} not found in {d} ({len(files)} .eng files)")
