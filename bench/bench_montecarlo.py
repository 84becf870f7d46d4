"""Monte Carlo throughput benchmark: N plan-and-fly 6-DOF runs; writes JSON to --out."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from speer_sim.campaign import montecarlo


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenario", default="test_pit_40m")
    ap.add_argument("--runs", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "montecarlo.json"))
    a = ap.parse_args()
    t0 = time.perf_counter()
    res = montecarlo.run(a.scenario, a.runs, a.seed, workers=a.workers, with_baseline=not a.no_baseline)
    wall = time.perf_counter() - t0
    s = montecarlo.summary(res)
    out = {
        "scenario": a.scenario,
        "runs": a.runs,
        "workers": a.workers,
        "cpus": os.cpu_count(),
        "baseline_included": not a.no_baseline,
        "wall_time_s": wall,
        "runs_per_s": a.runs / wall,
        "solve_time_s": res.solve_time_s,
        "fly_time_s": res.fly_time_s,
        "landed_fraction": s["landed_fraction"],
        "bot_clock_error_ms": s["bot_clock"]["error_ms"],
        "line_of_sight_blocked_fraction": s["line_of_sight"]["blocked_fraction"],
        "goal": "10000 runs < 60 s on 2 cores",
        "goal_met": a.runs >= 10000 and wall < 60.0,
    }
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
