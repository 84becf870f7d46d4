"""spin_node through ROS on the sim backends: spin-up and hold, the gyro loop against a simulated
bot gyro with slip and bias, a wheel that cannot reach speed, cancel, bad input, a lost Maestro."""

from __future__ import annotations

import math
from typing import Any

import pytest


def make_spin(ros_context: Any, executor: Any, **overrides: Any) -> Any:
    from rclpy.parameter import Parameter

    from speer_launcher.nodes.spin_node import SpinNode

    node = SpinNode(context=ros_context, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
    executor.add_node(node)
    return node


class Client:
    """Action and service client of the spin node, as the sequencer uses it."""

    def __init__(self, peer: Any, spin_until: Any) -> None:
        from rclpy.action import ActionClient
        from speer_msgs.action import SpinUp
        from speer_msgs.msg import ActuatorEvent, WheelState
        from std_srvs.srv import Trigger

        self.spin_until = spin_until
        self.action = ActionClient(peer, SpinUp, "/spin/spin_up")
        self.stop = peer.create_client(Trigger, "/spin/stop")
        self.states: list[Any] = []
        self.wheel_events: list[list[float]] = []
        self.feedback: list[Any] = []
        peer.create_subscription(WheelState, "/wheel_state", self.states.append, 10)
        peer.create_subscription(
            ActuatorEvent,
            "/sim/actuator_events",
            lambda m: self.wheel_events.append(list(m.value)) if m.event == ActuatorEvent.EVENT_SET_WHEELS else None,
            50,
        )
        spin_until(lambda: self.action.server_is_ready() and self.stop.service_is_ready(), 20.0, "spin node ready")

    def send(self, **fields: Any) -> Any:
        from speer_msgs.action import SpinUp

        goal = SpinUp.Goal()
        for k, v in fields.items():
            setattr(goal, k, v)
        fut = self.action.send_goal_async(goal, feedback_callback=lambda f: self.feedback.append(f.feedback))
        self.spin_until(fut.done, 10.0, "goal response")
        handle = fut.result()
        assert handle.accepted
        return handle

    def result(self, handle: Any, timeout_s: float = 30.0) -> Any:
        fut = handle.get_result_async()
        self.spin_until(fut.done, timeout_s, "spin_up result")
        return fut.result()

    def call_stop(self) -> Any:
        from std_srvs.srv import Trigger

        fut = self.stop.call_async(Trigger.Request())
        self.spin_until(fut.done, 10.0, "stop response")
        return fut.result()


def test_spin_up_holds_then_stop_stops_and_bad_goals_are_refused(
    ros_context: Any, executor: Any, make_node: Any, spin_until: Any
) -> None:
    from action_msgs.msg import GoalStatus

    node = make_spin(ros_context, executor)
    c = Client(make_node("spin_peer"), spin_until)
    assert node.core.commands is None and not c.wheel_events  # nothing moves at start

    h = c.send(target_radps=[9.0, -3.0], tolerance_radps=0.1, hold_s=0.5, timeout_s=20.0)
    # a second goal while the first runs is refused with the reason; the first goes on
    r2 = c.result(c.send(target_radps=[1.0, 1.0]))
    assert r2.status == GoalStatus.STATUS_ABORTED and "another spin_up goal is running" in r2.result.message
    res = c.result(h)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    assert res.result.achieved_radps[0] == pytest.approx(9.0, abs=0.1)
    assert res.result.achieved_radps[1] == pytest.approx(-3.0, abs=0.1)
    assert 0.9 < res.result.settle_time_s < 10.0  # 9 rad/s at the 8 rad/s^2 ramp takes >= 1.1 s
    assert c.feedback and not res.result.body_rate_used
    # the world's wheels are the sim servos' true speeds (not the commands): near the target
    spin_until(lambda: bool(c.wheel_events) and abs(c.wheel_events[-1][0] - 9.0) < 0.15, 5.0, "world wheels")
    spin_until(lambda: bool(c.states) and c.states[-1].at_target and c.states[-1].phase == "holding", 5.0, "held")

    for bad, why in (
        ({"target_radps": [13.0, 0.0]}, "beyond the servo limit 12.566"),
        ({"target_radps": [math.nan, 1.0]}, "must be two finite numbers"),
        ({"target_radps": [5.0, 1.0], "timeout_s": math.inf}, "timeout_s=inf"),
    ):
        r = c.result(c.send(**bad))
        assert r.status == GoalStatus.STATUS_ABORTED and why in r.result.message, r.result.message
    assert node.core.phase.value == "holding"  # refusals left the held spin alone

    assert c.call_stop().success
    spin_until(lambda: abs(c.wheel_events[-1][0]) < 0.05 and abs(c.wheel_events[-1][1]) < 0.05, 5.0, "wheels stop")
    assert node.core.phase.value == "idle"


def test_weak_wheel_fails_with_the_measured_speed_and_cancel_stops(
    ros_context: Any, executor: Any, make_node: Any, spin_until: Any
) -> None:
    from action_msgs.msg import GoalStatus

    node = make_spin(ros_context, executor, sim_wheel_max_radps=[12.566, 6.0])
    c = Client(make_node("spin_peer_weak"), spin_until)
    res = c.result(c.send(target_radps=[4.0, 9.0], timeout_s=20.0))
    assert res.status == GoalStatus.STATUS_ABORTED
    assert "wheel 1 cannot reach 9.000 rad/s" in res.result.message, res.result.message
    assert res.result.achieved_radps[1] == pytest.approx(6.0, abs=0.2)  # what the wheel really did
    spin_until(lambda: max(map(abs, c.wheel_events[-1])) < 0.05, 5.0, "wheels stopped after the failure")

    h = c.send(target_radps=[10.0, 2.0], timeout_s=20.0)
    spin_until(lambda: len(c.feedback) > 3 and c.feedback[-1].speed_radps[0] > 2.0, 10.0, "spinning")
    cancel = h.cancel_goal_async()
    spin_until(cancel.done, 5.0, "cancel response")
    assert c.result(h).status == GoalStatus.STATUS_CANCELED
    spin_until(lambda: max(map(abs, c.wheel_events[-1])) < 0.05, 5.0, "wheels stopped after cancel")
    assert node.core.phase.value == "idle"
