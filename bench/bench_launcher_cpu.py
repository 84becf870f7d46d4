"""CPU of the composed launcher, per executor (`events`, `threads`: speer_common/composed_executor.py).

1. Flight configuration (no /clock, the graph's own rates, sim backends, no world): the composed
   graph in a child process, settled, then its CPU (cores = CPU s / wall s) over --window seconds
   and the spin node's 50 Hz control loop period (each on_control call stamped, p50/p99/max), quiet
   and with a CPU hog on every other core (`loaded`).
2. A whole simulated mission (`make sim`'s scenario and parameters, bin/speer sim at --time-scale):
   the launcher's cores over the mission as the mission report reads them from /proc (start-up and
   sim time included), the wall time, the outcome and the touchdown.
Goals: mission < 0.15 cores at 1x, flight configuration less; loop p99 within 10 % of 20 ms loaded.
--rt-priority 0 10 (default): the flight configuration at the normal policy and with the executor's
thread at SCHED_RR 10 (`bringup --rt-priority`, the launcher's systemd unit).
Writes JSON to --out.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
REPO = Path(__file__).resolve().parents[1]

# make sim's mission (Makefile SIM_ARGS): the scenario, the solver told the lot, the rate timeout
SIM_SCENARIO = "test_pit_40m_calibrated_lot"
SIM_PARAMS = {"trajectory_solver.motor_lot_file": "motor_lot_calibrated_target.yaml", "spin.gyro_timeout_s": 3.0}


def _hog() -> None:
    while True:
        pass


def flight_child(kind: str, settle_s: float, window_s: float, rt_priority: int = 0) -> dict[str, Any]:
    """In this (child) process: the composed graph, no sim time, its CPU and the spin loop's periods."""
    import numpy as np
    import rclpy

    from speer_common.composed_executor import ComposedExecutor
    from speer_launcher.bringup.graph import load_graph
    from speer_launcher.nodes.bringup import compose

    rclpy.init()
    graph = load_graph()
    nodes = compose(graph, use_sim_time=False)
    stamps: list[float] = []
    spin = next(n for n, e in zip(nodes, graph.nodes, strict=True) if e.name == "spin")
    inner = spin.control_timer.callback

    def stamped() -> None:
        stamps.append(time.perf_counter())
        inner()

    spin.control_timer.callback = stamped  # before the executor takes the timer
    ex = ComposedExecutor(nodes, kind, graph.executor_threads, rt_priority=rt_priority)
    import threading

    t = threading.Thread(target=ex.spin, daemon=True)
    t.start()
    time.sleep(settle_s)  # imports, first renders and reconnects done (a benchmark, not a test)
    c0, w0, n0 = time.process_time(), time.monotonic(), len(stamps)
    time.sleep(window_s)
    c1, w1 = time.process_time(), time.monotonic()
    periods_ms = np.diff(np.array(stamps[n0:])) * 1e3
    ex.shutdown(timeout_sec=2.0)
    out = {
        "rt_priority": rt_priority,
        "realtime": list(ex.realtime),
        "cores": round((c1 - c0) / (w1 - w0), 3),
        "loop_period_ms": {
            "nominal": round(1e3 / float(spin.params["rate_hz"]), 2),
            "n": int(periods_ms.size),
            "p50": round(float(np.percentile(periods_ms, 50)), 2),
            "p99": round(float(np.percentile(periods_ms, 99)), 2),
            "max": round(float(periods_ms.max()), 2),
        },
    }
    os._exit(_print_json(out))


def _print_json(d: dict[str, Any]) -> int:
    print("RESULT " + json.dumps(d), flush=True)
    return 0


def flight(kind: str, loaded: bool, settle_s: float, window_s: float, rt_priority: int = 0) -> dict[str, Any]:
    hogs = []
    if loaded:
        for _ in range(max(1, (os.cpu_count() or 2) - 1)):
            h = multiprocessing.Process(target=_hog, daemon=True)
            h.start()
            hogs.append(h)
    try:
        proc = subprocess.run([sys.executable, __file__, "--flight-child", kind, "--settle", str(settle_s),
                               "--window", str(window_s), "--rt-priority", str(rt_priority)],
                              capture_output=True, text=True, timeout=300)
    finally:
        for h in hogs:
            h.terminate()
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")), "")
    if not line:
        raise RuntimeError(f"flight child ({kind}) gave no result: {proc.stderr[-800:]}")
    return dict(json.loads(line[len("RESULT "):]))


def mission(kind: str, time_scale: float) -> dict[str, Any]:
    """One make-sim mission with the launcher on `kind`; its report's launcher CPU and outcome."""
    import yaml

    from speer_common.paths import config_dir
    from speer_sim.campaign.mission_runner import MissionOptions, run_mission

    data = yaml.safe_load((config_dir() / "bringup.yaml").read_text())
    data["executor"] = kind
    with tempfile.TemporaryDirectory(prefix="bench_launcher_cpu_") as tmp:
        cfg = Path(tmp) / "bringup.yaml"
        cfg.write_text(yaml.safe_dump(data))
        t0 = time.monotonic()
        with open(os.devnull, "w") as quiet:
            rep = run_mission(MissionOptions(scenario=SIM_SCENARIO, seed=1, time_scale=time_scale,
                                             out_dir=Path(tmp) / "out", bringup_config=str(cfg),
                                             launcher_params=dict(SIM_PARAMS), progress=quiet))
        wall = time.monotonic() - t0
    cpu = rep.get("cpu", {})
    return {
        "time_scale": time_scale,
        "outcome": rep.get("outcome"),
        "touchdown_speed_mps": rep.get("touchdown_speed_mps"),
        "landing_error_m": rep.get("landing_error_m"),
        "wall_s": round(wall, 1),
        "launcher_cores": (cpu.get("launcher") or {}).get("cores"),
        "launcher_cpu_s": (cpu.get("launcher") or {}).get("cpu_s"),
        "cores": {name: c.get("cores") for name, c in cpu.items()},
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "launcher_cpu.json"))
    ap.add_argument("--executors", nargs="*", default=["events", "threads"])
    ap.add_argument("--settle", type=float, default=10.0)
    ap.add_argument("--window", type=float, default=20.0)
    ap.add_argument("--time-scale", type=float, nargs="*", default=[1.0], help="mission time scales (1 = real time)")
    ap.add_argument("--no-mission", action="store_true")
    ap.add_argument("--flight-child", default="", help=argparse.SUPPRESS)
    ap.add_argument("--rt-priority", type=int, nargs="*", default=[0, 10],
                    help="flight configuration: the executor thread's SCHED_RR priorities to measure (0: normal)")
    a = ap.parse_args()
    from speer_common.ros_env import isolate

    isolate()
    if a.flight_child:
        flight_child(a.flight_child, a.settle, a.window, a.rt_priority[0] if a.rt_priority else 0)
        return 0
    out: dict[str, Any] = {"flight": {}, "mission": {}}
    for kind in a.executors:
        out["flight"][kind] = {(state if prio == 0 else f"{state}_rr{prio}"): flight(
            kind, state == "loaded", a.settle, a.window, prio)
            for prio in a.rt_priority for state in ("quiet", "loaded")}
        print(f"[bench] flight {kind}: {out['flight'][kind]}", file=sys.stderr, flush=True)
    if not a.no_mission:
        for kind in a.executors:
            out["mission"][kind] = [mission(kind, s) for s in a.time_scale]
            print(f"[bench] mission {kind}: {out['mission'][kind]}", file=sys.stderr, flush=True)
    out["goal"] = "mission launcher_cores < 0.15 at 1x (flight less); loop p99 <= 1.1 x nominal loaded"
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(out, indent=2))
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
