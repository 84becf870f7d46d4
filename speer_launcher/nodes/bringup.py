"""`bringup`: the whole launcher graph from config/bringup.yaml, composed in one process (default)
or as separate processes (`--separate`), as `ros2 launch` would start it.

    ros2 run speer bringup [--config FILE] [-b NODE=BACKEND ...] [--use-sim-time] [--separate]
                           [--executor events|threads] [--rt-priority N]

Composed: every node in one process on the graph's `executor`
(speer_common/composed_executor.py): `events` (default), rclpy's EventsExecutor (the sequencer's
mission runs on a thread of its own), or `threads`, one MultiThreadedExecutor. Why one process:
a bare rclpy process costs ~60 MB RSS and the Pi Zero 2 W has ~360 MB usable, so ten launcher
processes would not fit (bench/bench_bringup_memory.py measures both). Separate: each node is its
own `lib/speer/<executable>` with the same --ros-args; a node that dies takes the bring-up down
(exit status 1) so a supervisor restarts the set.
A node that cannot start (unknown backend, bad parameter) stops the bring-up with its one-line
reason and exit status 2, and nothing is left running.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from typing import Any

from speer_common import heap
from speer_common.composed_executor import EXECUTORS
from speer_common.errors import StartupError
from speer_launcher.bringup.graph import Graph, GraphError, load_graph, ros_args


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="bringup", description="the SPEER launcher graph")
    ap.add_argument("--config", default="", help="bring-up YAML (default: config/bringup.yaml)")
    ap.add_argument(
        "-b",
        "--backend",
        action="append",
        default=[],
        metavar="NODE=BACKEND",
        help="override one node's backend, e.g. -b rangefinder=sf11_serial",
    )
    ap.add_argument(
        "-p",
        "--param",
        action="append",
        default=[],
        metavar="NODE.KEY=VALUE",
        help="set one node's parameter, e.g. -p trajectory_solver.scenario=test_pit_40m",
    )
    ap.add_argument("--use-sim-time", action="store_true", help="all nodes on /clock (simulated world)")
    ap.add_argument("--separate", action="store_true", help="one process per node instead of one composed process")
    ap.add_argument("--executor", choices=EXECUTORS, default=None,
                    help="composed: override the bring-up file's executor (events | threads)")
    ap.add_argument("--rt-priority", type=int, default=0, metavar="N",
                    help="composed: the executor's thread (every timer: the 50 Hz loops) at SCHED_RR N, the threads it "
                    "starts at SCHED_OTHER; 0 (default): the normal policy. Needs CAP_SYS_NICE or LimitRTPRIO >= N "
                    "(bin/speer install's launcher unit grants it); refused, the graph runs on with a WARN")
    return ap.parse_args(list(argv))


def backend_overrides(items: Sequence[str]) -> dict[str, str]:
    out = {}
    for item in items:
        name, sep, backend = item.partition("=")
        if not sep or not name or not backend:
            raise GraphError(f"backend override {item!r} must be NODE=BACKEND")
        out[name] = backend
    return out


def param_overrides(items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """NODE.KEY=VALUE items (VALUE parsed as YAML) -> {node: {key: value}}."""
    import yaml

    out: dict[str, dict[str, Any]] = {}
    for item in items:
        target, sep, value = item.partition("=")
        node, dot, key = target.partition(".")
        if not sep or not dot or not node or not key:
            raise GraphError(f"parameter override {item!r} must be NODE.KEY=VALUE")
        out.setdefault(node, {})[key] = yaml.safe_load(value) if value else ""
    return out


def node_class(spec: str) -> Any:
    module, _, cls = spec.partition(":")
    try:
        return getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError) as exc:
        raise GraphError(f"bring-up: cannot load node class {spec}: {exc}") from exc


def compose(graph: Graph, use_sim_time: bool, context: Any = None) -> list[Any]:
    """Construct every node of the graph in this process; on a failure destroy those made and raise."""
    nodes: list[Any] = []
    try:
        for entry in graph.nodes:
            cls = node_class(entry.cls)
            try:
                nodes.append(cls(cli_args=ros_args(entry, graph, use_sim_time), context=context))
            except StartupError as exc:
                raise StartupError(f"{entry.name}: {exc}") from exc
    except BaseException:
        for node in nodes:
            node.destroy_node()
        raise
    if use_sim_time:
        share_clock(nodes)
    return nodes


def share_clock(nodes: Sequence[Any]) -> int:
    """One /clock subscription for the whole composed graph: the first node's time source drives
    every node's clock. Why: rclpy gives each node with use_sim_time its own /clock subscription,
    and each delivery costs a callback and a wait-set rebuild in the one executor; ten nodes at the
    world's tick rate were half the composed process's CPU. Every node keeps use_sim_time true (what
    `ros2 param get` reports stays true). Returns the subscriptions removed (0 where rclpy's
    TimeSource lacks the attributes this relies on: then every node keeps its own)."""
    if len(nodes) < 2:
        return 0
    master = getattr(nodes[0], "_time_source", None)
    if master is None or not hasattr(master, "attach_clock"):
        return 0
    removed = 0
    for node in nodes[1:]:
        ts = getattr(node, "_time_source", None)
        sub = getattr(ts, "_clock_sub", None)
        clocks = getattr(ts, "_associated_clocks", None)
        if ts is None or sub is None or not isinstance(clocks, set):
            continue
        node.destroy_subscription(sub)
        ts._clock_sub = None
        clocks.discard(node.get_clock())
        master.attach_clock(node.get_clock())
        removed += 1
    return removed


def run_composed(graph: Graph, use_sim_time: bool, rt_priority: int = 0) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from speer_common.composed_executor import ComposedExecutor
    from speer_common.node_main import shutdown_guard

    rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)  # ours: safe first, then stop
    nodes: list[Any] = []
    try:
        nodes = compose(graph, use_sim_time)
        executor = ComposedExecutor(nodes, graph.executor, graph.executor_threads, rt_priority=rt_priority)

        def said(ok: bool, why: str) -> None:
            level = "" if ok else "WARN: executor thread not real-time: "
            print(f"bringup: {level}{why}", file=sys.stderr, flush=True)

        executor.on_realtime = said
        shutdown_guard(nodes, executor, on_stop=executor.request_stop).install()
        heap.start_trimmer()  # the composed process returns its bursts of temporaries
        print(
            f"bringup: {len(nodes)} nodes composed in pid {os.getpid()} ({graph.executor} executor): "
            f"{', '.join(graph.names())}",
            file=sys.stderr,
            flush=True,
        )
        executor.spin()
    except StartupError as exc:
        print(f"bringup: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


SEPARATE_SAFING_S = 130.0  # the sequencer's own bound (shutdown_safing_timeout_s) plus its exit


def executable_path(name: str) -> str:
    from ament_index_python.packages import get_package_prefix

    return os.path.join(get_package_prefix("speer"), "lib", "speer", name)


def run_separate(graph: Graph, use_sim_time: bool, poll_s: float = 0.2) -> int:
    procs: dict[str, subprocess.Popen[bytes]] = {}
    stop = False

    def on_signal(signum: int, frame: object) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    status = 0
    try:
        for entry in graph.nodes:
            procs[entry.name] = subprocess.Popen(
                [executable_path(entry.executable), *ros_args(entry, graph, use_sim_time)]
            )
        print(
            f"bringup: {len(procs)} node processes: " + ", ".join(f"{n}={p.pid}" for n, p in procs.items()),
            file=sys.stderr,
            flush=True,
        )
        while not stop:
            dead = {n: p.returncode for n, p in procs.items() if p.poll() is not None}
            if dead:
                print(f"bringup: node process(es) exited: {dead}; stopping the graph", file=sys.stderr)
                status = 2 if 2 in dead.values() else 1
                break
            time.sleep(poll_s)  # a supervisor loop, not a test wait
    finally:
        # the sequencer first, alone: its safing calls the other nodes, which must still be up
        seq = procs.get("sequencer")
        if seq is not None and seq.poll() is None:
            seq.send_signal(signal.SIGINT)
            try:
                seq.wait(timeout=SEPARATE_SAFING_S)
            except subprocess.TimeoutExpired:
                print(f"bringup: the sequencer's safing exceeded {SEPARATE_SAFING_S:g} s; stopping the rest",
                      file=sys.stderr)
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 15.0
        for p in procs.values():
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
    return status


def main(argv: Sequence[str] | None = None) -> int:
    raw = list(sys.argv[1:] if argv is None else argv)
    namespace = ""
    if "--ros-args" in raw:
        ros = raw[raw.index("--ros-args") :]
        raw = raw[: raw.index("--ros-args")]
        namespace = next((a.split(":=", 1)[1] for a in ros if a.startswith("__ns:=")), "")  # -r __ns:= moves the graph
    args = parse_args(raw)
    try:
        graph = load_graph(args.config or None, backend_overrides(args.backend), param_overrides(args.param))
        import dataclasses

        if namespace:
            graph = dataclasses.replace(graph, namespace="/" + namespace.strip("/"))
        if args.executor:
            graph = dataclasses.replace(graph, executor=args.executor)
    except GraphError as exc:
        print(f"bringup: {exc}", file=sys.stderr)
        return 2
    if args.separate:
        return run_separate(graph, args.use_sim_time)
    return run_composed(graph, args.use_sim_time, args.rt_priority)
