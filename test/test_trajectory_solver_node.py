"""trajectory_solver node: service round trip, latched topic, parameter validation."""

import math

import pytest

from speer_launcher.common.errors import StartupError


def _site(x, z, site_id=7):
    from speer_msgs.msg import LandingSite

    s = LandingSite()
    s.site_id = site_id
    s.position.x, s.position.z = x, z
    return s


def _call(executor, spin_until, client_node, site, angle=math.nan, model=""):
    from speer_msgs.srv import SolveLaunch

    cli = client_node.create_client(SolveLaunch, "solve")
    spin_until(lambda: cli.service_is_ready(), what="solve service")
    req = SolveLaunch.Request()
    req.site, req.launch_angle_rad, req.model = site, angle, model
    fut = cli.call_async(req)
    spin_until(fut.done, timeout_s=10.0, what="solve response")
    return fut.result()


def test_solve_service_and_latched_topic(ros_context, executor, spin_until, make_node):
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from speer_msgs.msg import LaunchSolution

    from speer_launcher.nodes.trajectory_solver_node import TrajectorySolverNode

    node = TrajectorySolverNode(context=ros_context, parameter_overrides=[Parameter("scenario", value="test_pit_40m")])
    executor.add_node(node)
    client = make_node("solver_client")
    res = _call(executor, spin_until, client, _site(17.0, -40.0), angle=math.radians(45.0))
    assert res.success, res.message
    sol = res.solution
    assert sol.feasible and sol.site_id == 7 and sol.motor == "D12"
    assert math.degrees(sol.launch_angle_rad) == pytest.approx(45.0)
    assert 0.0 < sol.ignition_time_s < sol.coast_time_s
    assert sol.predicted_touchdown_speed_mps < 0.5
    assert len(sol.wheel_speeds_radps) == 2
    got = []
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    client.create_subscription(LaunchSolution, "solution", got.append, qos)
    spin_until(lambda: bool(got), what="latched solution")
    assert got[-1].site_id == 7 and got[-1].feasible
    # infeasible: deep site with the D12 -> success False and the reason
    res = _call(executor, spin_until, client, _site(22.0, -80.0), angle=math.radians(45.0))
    assert not res.success and "impulse needed" in res.solution.reason
    # bad input -> input error, no crash
    res = _call(executor, spin_until, client, _site(17.0, 3.0))
    assert not res.success and "input error" in res.message and "z_m" in res.message
    assert node.input_errors == 1 and node.refusals == 1


def test_bad_parameters_fail_at_start(ros_context):
    from rclpy.parameter import Parameter

    from speer_launcher.nodes.trajectory_solver_node import TrajectorySolverNode

    with pytest.raises(StartupError, match="model"):
        TrajectorySolverNode(context=ros_context, parameter_overrides=[Parameter("model", value="magic")])
    with pytest.raises(StartupError, match="motor"):
        TrajectorySolverNode(context=ros_context, parameter_overrides=[Parameter("motor", value="Z99")])
    with pytest.raises(StartupError, match="gravity"):
        TrajectorySolverNode(context=ros_context, parameter_overrides=[Parameter("gravity_mps2", value=-1.0)])


def test_parameter_set_is_validated(ros_context, executor):
    from rclpy.parameter import Parameter

    from speer_launcher.nodes.trajectory_solver_node import TrajectorySolverNode

    node = TrajectorySolverNode(context=ros_context)
    executor.add_node(node)
    bad = node.set_parameters([Parameter("spin_direction", value=0)])
    assert not bad[0].successful and "spin_direction" in bad[0].reason
    ok = node.set_parameters([Parameter("model", value="impulsive")])
    assert ok[0].successful and node.params["model"] == "impulsive"
    low = node.set_parameters([Parameter("stop_height_m", value=-0.1)])
    assert not low[0].successful and "stop_height_m" in low[0].reason
    hover = node.set_parameters([Parameter("stop_height_m", value=0.2), Parameter("model", value="finite")])
    assert all(r.successful for r in hover) and node.params["stop_height_m"] == 0.2


def test_unplannable_site_answers_false_and_the_node_lives(ros_context, executor, spin_until, make_node):
    """A site under one stepper microstep used to raise ZeroDivisionError inside the solver."""
    from rclpy.parameter import Parameter

    from speer_launcher.nodes.trajectory_solver_node import TrajectorySolverNode

    node = TrajectorySolverNode(context=ros_context, parameter_overrides=[Parameter("gravity_mps2", value=0.01)])
    executor.add_node(node)
    client = make_node("solver_client")
    res = _call(executor, spin_until, client, _site(0.0028, -0.096), angle=math.radians(45.0))
    assert not res.success and "stroke rounds to 0 microsteps" in res.message
    res = _call(executor, spin_until, client, _site(17.0, -40.0), angle=math.radians(45.0))
    assert res.message.startswith(("ok", "infeasible")) and node.input_errors == 1
