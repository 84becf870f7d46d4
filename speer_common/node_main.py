"""The Jazzy `main()` pattern, once: init, spin, clean shutdown, one-line start-up errors."""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from speer_common.errors import StartupError

STOP_POLL_S = 0.25  # the longest a node process's spin waits before it looks for a stop
DRAIN_S = 0.3  # spun after the stop: the replies the safing produced go out


def run_node(factory: Callable[[], Any], args: Sequence[str] | None = None, threads: int = 0) -> int:
    """Build the node with `factory` and spin it; StartupError exits 2 with its message.
    threads > 0 spins a MultiThreadedExecutor (a node that blocks a callback while it waits for
    replies, like the sequencer's mission), else the default single-threaded executor."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=list(sys.argv if args is None else args), signal_handler_options=SignalHandlerOptions.NO)
    node = None
    # a signal while the node is being built (it is on the graph before its constructor returns) is
    # kept, not raised in the middle of it: the node is then destroyed (each safes its device) unspun
    early: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, _frame: early.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            node = factory()
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        executor = MultiThreadedExecutor(num_threads=threads) if threads > 0 else SingleThreadedExecutor()
        executor.add_node(node)
        stopped = threading.Event()
        guard = shutdown_guard([node], executor, on_stop=stopped.set)
        guard.install()
        if early:
            print(f"{_exe_name()}: {signal.Signals(early[0]).name} during start: stopping", file=sys.stderr)
            return 0
        # spin_once with a timeout, not spin(): rclpy's Executor.shutdown() from the safing thread
        # triggers its guard condition and destroys it at once; a spin that was between waits then
        # waits on a wait set without it, and with nothing else arriving (the world stopped, no
        # /clock) it never returned: the process was killed 10 s later instead of stopping
        while rclpy.ok() and not stopped.is_set():
            executor.spin_once(timeout_sec=STOP_POLL_S)
        drain(executor.spin_once)
        executor.shutdown(timeout_sec=1.0)
    except StartupError as exc:
        print(f"{_exe_name()}: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def drain(spin_once: Callable[..., Any], drain_s: float | None = None) -> None:
    """Spin a little after the stop, before the executor shuts down: what the safing finished (the
    mission's result to the operator, the last state) is still sent, not cut off with the spin."""
    end = time.monotonic() + (DRAIN_S if drain_s is None else drain_s)
    while time.monotonic() < end:
        spin_once(timeout_sec=0.05)


def shutdown_guard(nodes: Sequence[Any], executor: Any, timeout_s: float | None = None,
                   on_stop: Callable[[], None] | None = None) -> Any:
    """SIGINT/SIGTERM handlers (speer_common/safe_shutdown.py) that run every node's `safe_shutdown`
    (the sequencer's abort-and-safe of a running mission) while `executor` spins, then stop it."""
    from speer_common.safe_shutdown import SafeShutdown

    safers = [n for n in nodes if hasattr(n, "safe_shutdown")]
    limit = timeout_s if timeout_s is not None else max([float(getattr(n, "safe_shutdown_timeout_s", 0.0))
                                                         for n in safers] + [5.0])

    def safe(reason: str, deadline: float) -> str:
        return "; ".join(n.safe_shutdown(reason, deadline) for n in safers) or "nothing to safe beyond each node's own"

    def stop() -> None:
        # only the executor: its spin returns and the main thread destroys the nodes (each safes its
        # device) and shuts rclpy down; shutting the context down from here would break that spin.
        # on_stop: the spin's owner ends its loop itself (and shuts the executor down after it)
        if on_stop is not None:
            on_stop()
        else:
            executor.shutdown(timeout_sec=1.0)

    return SafeShutdown(safe, stop, limit)


def _exe_name() -> str:
    return sys.argv[0].rsplit("/", 1)[-1] if sys.argv and sys.argv[0] else "speer"


def not_built(capability: str) -> int:
    """Entry point of an executable whose capability is not built yet: say so, fail."""
    print(f"{_exe_name()}: not built yet: {capability}", file=sys.stderr)
    return 3
