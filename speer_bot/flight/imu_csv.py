"""IMU logs as CSV: header `t_s,ax,ay,az,gx,gy,gz` (seconds; body-frame specific force, m/s^2; body
rates, rad/s), one sample a line at the log's own rate. What bot-replay reads and the fixtures are."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
CSV_HEADER = "t_s,ax,ay,az,gx,gy,gz"


class ImuLogError(ValueError):
    """A log bot-replay cannot read: names the file and what is wrong."""


def write_csv(path: Path, t: FloatArray, accel: FloatArray, gyro: FloatArray) -> None:
    data = np.column_stack([t, accel, gyro])
    np.savetxt(path, data, fmt=["%.7f"] + ["%.6g"] * 6, delimiter=",", header=CSV_HEADER, comments="")


def read_csv(path: Path) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(t (N,), accel (N, 3), gyro (N, 3)); non-finite values are kept (the core judges them)."""
    try:
        with open(path, encoding="utf-8") as fh:
            header = fh.readline().strip().replace(" ", "")
    except OSError as exc:
        raise ImuLogError(f"{path}: {exc.strerror}") from exc
    if header != CSV_HEADER:
        raise ImuLogError(f"{path}: header must be {CSV_HEADER!r}, got {header!r}")
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise ImuLogError(f"{path}: {exc}") from exc
    if data.shape[0] == 0 or data.shape[1] != 7:
        raise ImuLogError(f"{path}: need rows of 7 numbers, got shape {data.shape}")
    return data[:, 0].copy(), data[:, 1:4].copy(), data[:, 4:7].copy()
