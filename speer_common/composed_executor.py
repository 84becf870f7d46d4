"""The executor of a composed process: rclpy's EventsExecutor, with the coroutines our callbacks
await stepped by the spin loop instead of by it.

Why the EventsExecutor: rclpy's Python executors rebuild the whole wait set (every subscription,
timer, service and guard condition of every node) in Python after each callback they take; the
ten launcher nodes spent most of the composed process's CPU on that (bench/bench_launcher_cpu.py).
The EventsExecutor keeps its queue in C++ and runs the callback it is told about, on the one
thread that spins it.

What the Jazzy EventsExecutor does not do, and what this module does instead:
- a service callback that is a coroutine function: the executor sends the coroutine itself as the
  response (a TypeError). Each such service's send_response is replaced (on the instance) by one
  that parks the coroutine and sends what it returns with the request's header.
- a coroutine parked on a future (an action's execute waiting for the wheels, a measure waiting
  for its readings): the executor runs it again without pause until the future is done, a core at
  100 % (and every other Python thread starved of the GIL) for as long as it waits. Every action
  server's execute is therefore parked here too (its notify_execute replaced on the instance).
Parked coroutines are stepped after each event the executor ran (the event may have completed
what they await: a reply, a reading, a timer tick) and at least every SPIN_ONCE_S; a thread that
completes one from outside wakes the executor (`wake()`). No coroutine is stepped by two threads:
the spin loop's thread does it all.

`threads` (ComposedExecutor kind) is rclpy's MultiThreadedExecutor for the whole graph: the model
the graph ran on before, kept for comparison and for an rclpy without the EventsExecutor.
"""

from __future__ import annotations

import inspect
import threading
from collections.abc import Callable, Coroutine, Sequence
from typing import Any

EXECUTORS = ("events", "threads")
SPIN_ONCE_S = 0.1  # the longest the spin loop stays in C++ with no event (parked coroutines, signals)


def run_in_thread(node: Any, fn: Callable[..., Any], *args: Any, name: str = "") -> Any:
    """fn(*args) on a thread of its own; returns an rclpy Future of its result (or its exception)
    for a coroutine callback of `node` to await, and wakes the node's executor when it is done.
    Why: on the one EventsExecutor thread a long computation in a callback (the site ranking, the
    sequencer's whole mission) holds every node's timers (the Tic's 1 s command timeout, the 50 Hz
    spin loop); on a thread of its own it shares the GIL with them in 5 ms turns instead."""
    from rclpy.task import Future

    done: Future = Future()
    executor = node.executor

    def work() -> None:
        try:
            done.set_result(fn(*args))
        except Exception as exc:  # noqa: BLE001 - handed to the awaiting coroutine, raised there
            done.set_exception(exc)
        if executor is not None:
            executor.wake()  # a Python executor looks at its tasks only when woken

    threading.Thread(target=work, name=name or f"{node.get_name()}_work", daemon=True).start()
    return done


class CoroutineLot:
    """Coroutines stepped by the spin loop (step_all), each until it returns; on_done gets what it
    returned. One that raises stops the spin: the same as an exception in any callback."""

    def __init__(self) -> None:
        self._parked: list[tuple[Coroutine[Any, Any, Any], Callable[[Any], None] | None]] = []
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._parked)

    def park(self, coro: Coroutine[Any, Any, Any], on_done: Callable[[Any], None] | None = None) -> None:
        with self._lock:
            self._parked.append((coro, on_done))

    def step_all(self) -> None:
        with self._lock:
            parked, self._parked = self._parked, []
        waiting = []
        try:
            while parked:
                coro, on_done = parked.pop(0)
                try:
                    coro.send(None)
                except StopIteration as stop:
                    if on_done is not None:
                        on_done(stop.value)
                    continue
                waiting.append((coro, on_done))
        finally:
            with self._lock:
                self._parked[:0] = waiting + parked  # raised: the others stay parked, in order


def park_coroutine_callbacks(node: Any, lot: CoroutineLot) -> int:
    """Every coroutine service callback and every action execute of `node` runs in `lot`, not in
    the executor; returns how many entities were changed."""
    count = 0
    for srv in list(node.services):
        if inspect.iscoroutinefunction(srv.callback):
            srv.send_response = _ParkedResponse(srv.send_response, lot)
            count += 1
    for waitable in list(node.waitables):
        if hasattr(waitable, "notify_execute") and hasattr(waitable, "_execute_goal"):
            waitable.notify_execute = _ParkedExecute(waitable, lot)
            count += 1
    return count


class _ParkedResponse:
    """A service's send_response: a coroutine response is parked and what it returns is sent with
    the request's header; anything else is sent at once."""

    def __init__(self, send: Callable[[Any, Any], None], lot: CoroutineLot) -> None:
        self._send, self._lot = send, lot

    def __call__(self, response: Any, header: Any) -> None:
        if inspect.iscoroutine(response):
            self._lot.park(response, lambda result: self._send(result, header))
        else:
            self._send(response, header)


class _ParkedExecute:
    """An ActionServer's notify_execute: rclpy's own _execute_goal coroutine (the user's execute,
    the terminal state, the result stored for the clients) parked, as rclpy would schedule it."""

    def __init__(self, server: Any, lot: CoroutineLot) -> None:
        self._server, self._lot = server, lot

    def __call__(self, goal_handle: Any, execute_callback: Any) -> None:
        callback = execute_callback or self._server._execute_callback
        if callback is None:
            return
        self._lot.park(self._server._execute_goal(callback, goal_handle))


class ComposedExecutor:
    """Spins a composed graph: `events` on one EventsExecutor with a CoroutineLot (see the module),
    `threads` on one MultiThreadedExecutor of `threads`. spin() returns after request_stop() (a
    moment's drain, then the executor shut down), shutdown() or the context's shutdown."""

    def __init__(self, nodes: Sequence[Any], kind: str = "events", threads: int = 8, context: Any = None,
                 rt_priority: int = 0) -> None:
        import rclpy

        if kind not in EXECUTORS:
            raise ValueError(f"executor {kind!r} is not one of {', '.join(EXECUTORS)}")
        self.kind = kind
        # > 0: the spinning thread asks SCHED_RR at this priority (its timers are the 50 Hz loops);
        # threads it starts (the mission, the site ranking, sim renders) begin at SCHED_OTHER
        self.rt_priority = int(rt_priority)
        self.realtime: tuple[bool, str] = (False, "not asked")
        self.on_realtime: Callable[[bool, str], None] | None = None  # told what the spinning thread got
        self._context = context if context is not None else rclpy.get_default_context()
        self._stopped = threading.Event()
        self._spun = threading.Event()  # set when spin() has shut the executor down and returned
        self._spinner: threading.Thread | None = None
        self._at_once = False  # shutdown(): no drain
        self.lot = CoroutineLot()
        self.executor: Any
        if kind == "events":
            from rclpy.experimental import EventsExecutor

            self.executor = EventsExecutor(context=context)
            for node in nodes:
                self.executor.add_node(node)
                park_coroutine_callbacks(node, self.lot)
        else:
            from rclpy.executors import MultiThreadedExecutor

            self.executor = MultiThreadedExecutor(num_threads=threads, context=context)
            for node in nodes:
                self.executor.add_node(node)

    def spin(self) -> None:
        # spin_once in a loop, never the executors' spin(): each return is where the parked
        # coroutines step and the process's signal handlers (Python, main thread) get to run, and
        # a stop is seen (rclpy's Executor.shutdown from another thread could leave spin() waiting)
        if self.rt_priority > 0:
            from speer_common.rt_sched import set_realtime

            self.realtime = set_realtime(self.rt_priority, "rr", reset_on_fork=True)
            if self.on_realtime is not None:
                self.on_realtime(*self.realtime)
        self._spinner = threading.current_thread()
        self._spun.clear()
        try:
            while not self._stopped.is_set() and self._context.ok():
                self._spin_once(SPIN_ONCE_S)
            if self._context.ok() and not self._at_once:
                from speer_common.node_main import drain

                drain(self._spin_once)
            self.executor.shutdown(timeout_sec=1.0)
        finally:
            self._spun.set()

    def _spin_once(self, timeout_sec: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_sec)
        if len(self.lot):
            self.lot.step_all()

    def request_stop(self) -> None:
        """End spin() (from any thread): it spins a moment more for the replies in flight, then
        shuts the executor down and returns."""
        self._stopped.set()
        self.executor.wake()

    def wake(self) -> None:
        """From another thread: something a parked coroutine awaits is done; step it soon."""
        self.executor.wake()

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        """Stop at once (no drain); True when the executor stopped within timeout_sec. While another
        thread spins, that thread shuts the executor down as its loop ends: the EventsExecutor's
        shutdown from a second thread in the middle of a spin_once tore its entity table
        ("Couldn't find sub-entities entry for removed Waitable", a fatal error at times)."""
        self._at_once = True
        self._stopped.set()
        spinner = self._spinner
        if spinner is not None and spinner is not threading.current_thread() and spinner.is_alive():
            self.executor.wake()
            return self._spun.wait(timeout_sec)
        return bool(self.executor.shutdown(timeout_sec=timeout_sec))
