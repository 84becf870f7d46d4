"""The composed executor: coroutines parked in the lot (pure), then a node on the EventsExecutor whose
coroutine service and action execute await futures that other callbacks (a timer) and another thread
complete: each answers, and the process stays near idle while they wait (no busy re-run)."""

from __future__ import annotations

import threading
import time
from typing import Any

import pytest

from speer_common.composed_executor import ComposedExecutor, CoroutineLot


class _Gate:
    """An awaitable that is pending until opened (rclpy's Future yields None the same way)."""

    def __init__(self) -> None:
        self.open = False

    def __await__(self) -> Any:
        while not self.open:
            yield
        return "opened"


def test_the_lot_steps_each_coroutine_until_it_returns_and_hands_over_its_value() -> None:
    lot, got = CoroutineLot(), []
    gate = _Gate()

    async def waits() -> str:
        return str(await gate) + " late"

    async def at_once() -> str:
        return "now"

    lot.park(waits(), got.append)
    lot.park(at_once(), got.append)
    lot.step_all()
    assert got == ["now"] and len(lot) == 1
    lot.step_all()
    assert len(lot) == 1
    gate.open = True
    lot.step_all()
    assert got == ["now", "opened late"] and len(lot) == 0


def test_a_coroutine_that_raises_stops_the_step_and_the_others_stay_parked() -> None:
    lot, got = CoroutineLot(), []

    async def fails() -> None:
        raise RuntimeError("broken callback")

    gate = _Gate()

    async def waits() -> str:
        return str(await gate)

    lot.park(fails())
    lot.park(waits(), got.append)
    with pytest.raises(RuntimeError, match="broken callback"):
        lot.step_all()
    assert len(lot) == 1
    gate.open = True
    lot.step_all()
    assert got == ["opened"]


def test_coroutine_service_and_action_answer_on_the_events_executor_without_spinning_hot(ros_context: Any) -> None:
    from rclpy.action import ActionClient, ActionServer
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.task import Future
    from speer_msgs.action import Preload
    from std_srvs.srv import Trigger

    server = Node("composed_server", context=ros_context)
    client = Node("composed_client", context=ros_context)
    by_timer: list[Future] = []

    def tick() -> None:  # a reply arriving: completes what the callbacks await
        while by_timer:
            by_timer.pop().set_result("timer")

    server.create_timer(0.3, tick)

    async def on_trigger(_req: Any, resp: Any) -> Any:
        fut: Future = Future()
        by_timer.append(fut)
        resp.success, resp.message = True, str(await fut)
        return resp

    server.create_service(Trigger, "composed_trigger", on_trigger)
    composed: ComposedExecutor | None = None

    async def execute(handle: Any) -> Any:
        fut: Future = Future()

        def other_thread() -> None:  # the sequencer's mission thread completing its future
            time.sleep(0.3)
            fut.set_result("thread")
            assert composed is not None
            composed.wake()

        threading.Thread(target=other_thread, daemon=True).start()
        message = await fut
        handle.succeed()
        return Preload.Result(success=True, message=str(message))

    ActionServer(server, Preload, "composed_preload", execute_callback=execute)
    composed = ComposedExecutor([server], "events", context=ros_context)
    spinner = threading.Thread(target=composed.spin, daemon=True)
    spinner.start()
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(client)
    try:
        cli = client.create_client(Trigger, "composed_trigger")
        actions = ActionClient(client, Preload, "composed_preload")
        assert cli.wait_for_service(timeout_sec=5.0) and actions.wait_for_server(timeout_sec=5.0)
        cpu0 = time.thread_time()
        spin_cpu0 = time.process_time()
        fut = cli.call_async(Trigger.Request())
        ex.spin_until_future_complete(fut, timeout_sec=5.0)
        if not fut.done():
            pytest.fail("the coroutine service never answered on the events executor")
        assert fut.result().message == "timer"
        send = actions.send_goal_async(Preload.Goal())
        ex.spin_until_future_complete(send, timeout_sec=5.0)
        assert send.done() and send.result().accepted
        result = send.result().get_result_async()
        ex.spin_until_future_complete(result, timeout_sec=5.0)
        if not result.done():
            pytest.fail("the parked action execute never finished on the events executor")
        assert result.result().result.message == "thread"
        # the whole process (both executors, the waits of ~0.6 s) far from a core: nothing re-ran hot
        others = (time.process_time() - spin_cpu0) - (time.thread_time() - cpu0)
        assert others < 0.3, f"{others:.2f} s of CPU in 0.6 s of waiting: a parked coroutine spun"
    finally:
        composed.shutdown(timeout_sec=2.0)
        spinner.join(timeout=5.0)
        ex.shutdown()
        server.destroy_node()
        client.destroy_node()
    assert not spinner.is_alive()


def test_the_executor_thread_runs_round_robin_and_the_threads_it_starts_do_not(ros_context: Any) -> None:
    """rt_priority: the spinning thread asks SCHED_RR (its timers are the 50 Hz loops); a worker it
    starts (run_in_thread: the mission, the site ranking) begins at SCHED_OTHER. Where the system
    refuses (no CAP_SYS_NICE, no LimitRTPRIO) the executor says why and spins on at the normal policy."""
    import os

    from rclpy.node import Node

    from speer_common.composed_executor import run_in_thread

    node = Node("composed_rt", context=ros_context)
    seen: dict[str, int] = {}
    told: list[tuple[bool, str]] = []

    def policy() -> int:
        return os.sched_getscheduler(0) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)

    def tick() -> None:
        if "timer" not in seen:
            seen["timer"] = policy()
            run_in_thread(node, lambda: seen.setdefault("worker", policy()), name="rt_probe")

    node.create_timer(0.05, tick)
    composed = ComposedExecutor([node], "events", context=ros_context, rt_priority=5)
    composed.on_realtime = lambda ok, why: told.append((ok, why))
    spinner = threading.Thread(target=composed.spin, daemon=True)
    spinner.start()
    try:
        deadline = time.monotonic() + 5.0
        while "worker" not in seen and time.monotonic() < deadline:
            time.sleep(0.02)
        assert "worker" in seen, seen
        assert told == [composed.realtime], told
        ok, why = composed.realtime
        if ok:
            assert why == "SCHED_RR priority 5" and seen["timer"] == os.SCHED_RR
        else:  # refused: said with the limit to grant, and the loops run at the normal policy
            assert "LimitRTPRIO" in why or "not available" in why, why
            assert seen["timer"] == os.SCHED_OTHER
        assert seen["worker"] == os.SCHED_OTHER  # a worker never inherits the loops' priority
    finally:
        composed.shutdown(timeout_sec=2.0)
        node.destroy_node()
