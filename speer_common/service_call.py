"""A service call a coroutine callback can await with a deadline.

Why: `await client.call_async(req)` waits for ever when the server dies between the request and
its answer (rclpy keeps the request pending). This future resolves to the response, or to None
once timeout_s has passed; a late answer is then dropped (the pending request is removed)."""

from __future__ import annotations

from typing import Any


def call_with_timeout(node: Any, client: Any, request: Any, timeout_s: float) -> Any:
    """An rclpy Future of client's response to request, or of None after timeout_s."""
    from rclpy.task import Future

    out: Future = Future()
    pending = client.call_async(request)
    timer: Any = None

    def finish(value: Any) -> None:
        if timer is not None:
            timer.cancel()
            node.destroy_timer(timer)
        if not out.done():
            out.set_result(value)

    def answered(fut: Any) -> None:
        finish(fut.result() if fut.exception() is None else None)

    def expired() -> None:
        if not pending.done():
            client.remove_pending_request(pending)
        finish(None)

    timer = node.create_timer(max(float(timeout_s), 1e-3), expired)
    pending.add_done_callback(answered)
    return out
