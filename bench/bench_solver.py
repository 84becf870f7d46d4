"""Solve latency of a full finite-burn plan (D12, 40 m pit, lip 5 m): p50/p99 as JSON.

Usage: python bench/bench_solver.py [--out bench/results/solver.json] [--count N]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from speer_common.motor import load_motor
from speer_common.plan import LaunchSite, PitGeometry
from speer_launcher.flight_dynamics.solver import solve


def percentile(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, max(0, math.ceil(q * len(s)) - 1))]


def measure(count: int, angle: float | None) -> dict[str, float]:
    motor = load_motor("D12")
    geometry = PitGeometry(lip_distance_m=5.0, floor_depth_m=40.0, far_wall_distance_m=70.0)
    sites = [LaunchSite(15.0 + 4.0 * k / 49.0, -40.0 + (k % 7) * 0.1) for k in range(50)]
    for site in sites[:5]:  # warm the per-motor tables, as a running node would be
        solve(site, geometry, motor, gravity_mps2=1.62, angle_rad=angle)
    times: list[float] = []
    feasible = 0
    for i in range(count):
        site = sites[i % len(sites)]
        t0 = time.perf_counter()
        sol = solve(site, geometry, motor, gravity_mps2=1.62, angle_rad=angle)
        times.append(time.perf_counter() - t0)
        feasible += sol.feasible
    return {
        "count": count,
        "feasible": feasible,
        "p50_ms": 1e3 * percentile(times, 0.50),
        "p99_ms": 1e3 * percentile(times, 0.99),
        "max_ms": 1e3 * max(times),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="bench/results/solver.json")
    parser.add_argument("--count", type=int, default=1000)
    args = parser.parse_args()
    result = {
        "benchmark": "solver: full finite-burn plan (D12, 40 m pit)",
        "goal_p99_ms": 5.0,
        "fixed_angle_45deg": measure(args.count, math.radians(45.0)),
        "auto_angle": measure(args.count, None),
        "machine": {
            "platform": platform.platform(),
            "machine": platform.machine(),
            "processor": platform.processor(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
        },
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
