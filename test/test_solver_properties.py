"""Hypothesis: random reachable sites land soft in an independent replay; no input crashes."""

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from replay import replay

from speer_launcher.flight_dynamics.motor import load_motor
from speer_launcher.flight_dynamics.plan import InputError, LaunchSite, LaunchSolution, PitGeometry
from speer_launcher.flight_dynamics.solver import solve, solve_lip_depth

D12 = load_motor("D12")
FAST = settings(max_examples=25, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(
    depth=st.floats(8.0, 68.0),
    lip=st.floats(2.0, 10.0),
    angle=st.one_of(st.none(), st.floats(30.0, 60.0)),
    gravity=st.floats(1.60, 1.64),
)
def test_reachable_sites_replay_soft(depth, lip, angle, gravity):
    th = None if angle is None else math.radians(angle)
    sol = solve_lip_depth(lip, depth, D12, gravity_mps2=gravity, angle_rad=th)
    if not sol.feasible:  # only the envelope's edge: the solver must say why
        assert sol.reason
        return
    speed, _v, pos = replay(sol, D12, 0.04)
    assert speed < 0.5
    assert abs(speed - sol.predicted_touchdown_speed_mps) < 0.02
    assert abs(pos[0] - sol.site_x_m) < 0.05


finite_or_not = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-200.0, 200.0))


@settings(max_examples=60, derandomize=True, deadline=None)
@given(x=finite_or_not, z=finite_or_not, g=finite_or_not, lip=finite_or_not, angle=st.one_of(st.none(), finite_or_not))
def test_no_input_crashes(x, z, g, lip, angle):
    try:
        sol = solve(LaunchSite(x, z), PitGeometry(lip, 40.0, abs(lip) + 60.0), D12, gravity_mps2=g, angle_rad=angle)
    except InputError as exc:
        assert str(exc)
    else:
        assert isinstance(sol, LaunchSolution)
        assert sol.feasible or sol.reason
