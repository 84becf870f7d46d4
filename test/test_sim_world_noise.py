"""The noise-free world flies a plan as the noise-free Monte Carlo does: one physics on both paths.

The world's release always drew spring-efficiency and wheel-slip noise; the nominal 40 m plan then
landed at ~2.1 m/s in the world (seed 3) against ~0.1 m/s in the noise-free Monte Carlo, and
nothing showed that the gap was only noise. With noise=False both paths fly the same initial state
through the same flight core (flight.fly); the world only integrates on finer steps (0.01 / 0.005 s,
recorded for the node) than Monte Carlo's default (0.05 / 0.01 s), which moves touchdown by ~1e-7
m/s here. The tolerances (5 mm/s, 5 mm) are therefore a wide margin over the integrator and still
far below what any model difference shows: a 0.2 per mille slower stroke moves this knife-edge
plan's touchdown by ~0.3 m/s (test_sim_montecarlo), the bot clock's 0.6 ms by ~0.3 m/s too.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from speer_sim.campaign import montecarlo as mc
from speer_sim.world import scenario
from speer_sim.world.bot_timing import LaunchDetection
from speer_sim.world.world import SimWorld

SPEED_TOL_MPS = 0.005
POINT_TOL_M = 0.005


@pytest.fixture(scope="module")
def nominal() -> tuple[scenario.Scenario, Any]:
    """The nominal test_pit_40m plan, solved as Monte Carlo solves it (noise-free measurement)."""
    sc = scenario.load("test_pit_40m")
    r, el = mc.measure(sc, mc.Draws.none(1))
    plans = mc.plan_all(sc, r, el, "finite", None, 1)
    assert plans[0] is not None and plans[0].feasible, plans[0]
    return sc, plans[0]


def _fly_in_world(sc: scenario.Scenario, plan: Any, ignition_after_exit_s: float, **kw: Any) -> SimWorld:
    """The plan's commands as the launcher's backends send them; ignition at the time the bot ignites,
    counted (as Monte Carlo counts it) from the true separation, the world's release_t."""
    w = SimWorld(sc, **kw)
    w.set_elevation(plan.launch_angle_rad)
    w.set_preload(float(sc.truth.compression_m(plan.stepper_target_microsteps)))
    w.set_wheels(*plan.wheel_speeds_radps)
    w.load_attitude(mc.plan_loading_attitude(plan))
    w.release(0.0)
    assert w.release_t is not None
    w.ignite(w.release_t + ignition_after_exit_s)
    return w


def _perfect_clock(det: LaunchDetection) -> np.ndarray:
    assert det.firing_error_s is not None
    return -(det.exit_error_s + det.firing_error_s)


def _touchdown(w: SimWorld) -> tuple[float, np.ndarray]:
    assert w._flight is not None and bool(w._flight.touched[0])
    end = w.bot(1e3)
    assert end.phase == "landed"
    return float(w._flight.speed_mps[0]), end.p


@pytest.mark.parametrize("seed", [0, 3])
def test_noise_free_world_lands_where_and_as_the_noise_free_monte_carlo(nominal, seed: int) -> None:  # type: ignore[no-untyped-def]
    """Perfect clock: the bot ignites exactly the plan's ignition time after the true tube exit."""
    sc, plan = nominal
    b = mc.fly_plans(sc, [plan], mc.Draws.none(1), correction=_perfect_clock)
    assert b.result.ignition_s[0] == pytest.approx(plan.ignition_time_s, abs=1e-12)
    w = _fly_in_world(sc, plan, plan.ignition_time_s, seed=seed, noise=False)
    speed, p = _touchdown(w)
    assert w._state0 is not None
    assert float(np.linalg.norm(w._state0.v[0])) == pytest.approx(b.launch_speed_mps[0], rel=1e-12)
    np.testing.assert_allclose(w._state0.q[0], b.exit_attitude[0], atol=1e-12)
    assert speed == pytest.approx(b.touchdown_speed_mps[0], abs=SPEED_TOL_MPS)
    np.testing.assert_allclose(p, b.result.p[0], atol=POINT_TOL_M)


def test_the_bot_clock_is_the_rest_of_the_gap(nominal) -> None:  # type: ignore[no-untyped-def]
    """Monte Carlo's default bot ignites on its own IMU clock (the real flight core: its detected
    exit plus the plan, at the nearest sample, bot_flight.py); fed that ignition time, the
    noise-free world lands as that Monte Carlo run does too."""
    sc, plan = nominal
    b = mc.fly_plans(sc, [plan], mc.Draws.none(1))
    t_ign = float(b.result.ignition_s[0])
    assert t_ign == pytest.approx(plan.ignition_time_s + b.clock_error_s[0], abs=0.5 / 1660.0 + 1e-9)
    speed, p = _touchdown(_fly_in_world(sc, plan, t_ign, noise=False))
    assert speed == pytest.approx(b.touchdown_speed_mps[0], abs=SPEED_TOL_MPS)
    np.testing.assert_allclose(p, b.result.p[0], atol=POINT_TOL_M)


def test_noise_is_on_by_default_and_only_noise_moves_the_world(nominal) -> None:  # type: ignore[no-untyped-def]
    """The default world still draws its noise (seed 3: the colleague's hard landing); without it
    the seed changes nothing."""
    sc, plan = nominal
    noisy, _ = _touchdown(_fly_in_world(sc, plan, plan.ignition_time_s, seed=3))
    quiet3, p3 = _touchdown(_fly_in_world(sc, plan, plan.ignition_time_s, seed=3, noise=False))
    quiet7, p7 = _touchdown(_fly_in_world(sc, plan, plan.ignition_time_s, seed=7, noise=False))
    assert SimWorld(sc).noise is True
    assert noisy > 1.0 > quiet3
    assert quiet7 == quiet3 and np.array_equal(p7, p3)


def test_sim_world_node_noise_parameter(ros_context: Any) -> None:
    from rclpy.parameter import Parameter

    from speer_common.errors import ParameterRangeError
    from speer_sim.nodes.sim_world_node import SimWorldNode

    node = SimWorldNode(context=ros_context)
    try:
        assert node.world.noise is True
        assert not node.set_parameters([Parameter("noise", value=False)])[0].successful  # read-only
        assert node.world.noise is True
    finally:
        node.destroy_node()
    node = SimWorldNode(context=ros_context, parameter_overrides=[Parameter("noise", value=False)])
    try:
        assert node.world.noise is False
    finally:
        node.destroy_node()
    with pytest.raises(ParameterRangeError, match="noise"):
        SimWorldNode(context=ros_context, parameter_overrides=[Parameter("noise", value="yes")]).destroy_node()
