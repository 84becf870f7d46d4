"""The sequencer's safety rules with plain values (speer_launcher/mission/rules.py): no ROS."""

from __future__ import annotations

import math

import pytest

from speer_common.bot_state import BotState
from speer_launcher.mission import rules
from speer_launcher.mission.ports import StepError


def view(state: BotState, plan_id: int = 3, armed: bool = False, stamp_s: float = 10.0) -> rules.BotStateView:
    return rules.BotStateView(int(state), plan_id, armed, stamp_s, "why", 7.25)


def test_gyro_at_rest_takes_the_mean_and_refuses_a_moving_or_uncalibrated_bot() -> None:
    noisy = [(0.01, -0.01, 0.0), (-0.01, 0.01, 0.0)] * 50  # noise averages out
    assert rules.gyro_at_rest(noisy, 0.02) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(StepError, match=r"0\.0500 rad/s > 0\.0200"):
        rules.gyro_at_rest([(0.0, 0.0, 0.05)] * 10, 0.02)
    with pytest.raises(StepError, match="no gyro samples"):
        rules.gyro_at_rest([], 0.02)
    with pytest.raises(StepError):
        rules.gyro_at_rest([(math.nan, 0.0, 0.0)], 0.02)


def test_an_arm_for_another_plan_checksum_stops_the_mission() -> None:
    assert rules.arm_ack_problem("ab" * 32, "ab" * 32) is None
    assert "not the uploaded" in (rules.arm_ack_problem("cd" * 32, "ab" * 32) or "")
    assert "(none)" in (rules.arm_ack_problem("", "") or "")  # nothing was verified: never release


@pytest.mark.parametrize(
    ("s", "now", "expect"),
    [
        (None, 10.0, "no /bot/flight_state"),
        (view(BotState.ARMED, armed=True), 12.0, None),
        (view(BotState.ARMED, armed=True), 13.5, "3.5 s old"),  # stale
        (view(BotState.PLAN_LOADED, armed=False), 10.5, "armed False"),  # disarmed itself after the ack
        (view(BotState.ARMED, plan_id=4, armed=True), 10.5, "plan 4"),  # another plan
    ],
)
def test_release_needs_a_fresh_armed_state_for_this_plan(s: rules.BotStateView | None, now: float,
                                                           expect: str | None) -> None:
    why = rules.armed_for_plan(s, 3, now, max_age_s=3.0)
    assert (why is None) if expect is None else (why is not None and expect in why and "not releasing" in why)


def test_track_outcome_from_the_final_state() -> None:
    assert not rules.is_final(None) and not rules.is_final(view(BotState.COAST))
    landed = rules.track_outcome(view(BotState.SCIENCE), 3000, 0)
    assert (landed.final_state, landed.ignited, landed.landed, landed.detail) == ("SCIENCE", True, True, "")
    assert landed.ignition_bot_time_s == 7.25 and landed.packets_received == 3000
    safed = rules.track_outcome(view(BotState.SAFED), 10, 2)
    assert rules.is_final(view(BotState.SAFED)) and not safed.ignited and not safed.landed
    assert safed.detail == "final state SAFED" and safed.packets_lost == 2


def test_the_rover_turns_a_site_into_the_launch_plane() -> None:
    assert rules.rover_turn_rad(20.0, 0.05, 0.1) == 0.0  # within the tolerance: no turn
    turn = rules.rover_turn_rad(20.0, 2.0, 0.1)
    assert turn == pytest.approx(math.atan2(2.0, 20.0)) and turn > 0  # REP 103: +y is to the left, CCW
    assert rules.rover_turn_rad(20.0, -2.0, 0.1) < 0
    x, y, z = rules.in_plane_after_turn(20.0, 2.0, -40.0)
    assert (x, y, z) == (pytest.approx(math.hypot(20.0, 2.0)), 0.0, -40.0)
    with pytest.raises(StepError):
        rules.rover_turn_rad(math.nan, 1.0, 0.1)


def test_a_restarted_sequencer_builds_the_launch_frame_on_the_rovers_heading_not_the_start_heading() -> None:
    # the launcher died with the rover turned -10.84 deg onto a site; restarted, it keeps the configured 0
    start, turned = 0.0, math.radians(-10.84)
    assert rules.rover_heading_rad(start, turned) == turned  # the rover's report wins
    assert rules.rover_heading_rad(turned, None) == turned  # a rover that reports none: the heading kept
    assert rules.rover_heading_rad(turned, math.nan) == turned
    # why it matters: a site the image shows at -11.9 deg, 29.3 m out on the floor, pointed at in the
    # believed frame, is ranged where the beam goes in the rover's: 2 R sin(turn / 2) = 5.5 m beside it
    # (test_pit_40m_calibrated_lot: the floor there 0.0-0.6 m off the site's, the range off by as much)
    site_bearing, site_distance = math.radians(-11.9), 29.3

    def on_floor(heading: float) -> tuple[float, float]:
        a = heading + site_bearing
        return site_distance * math.cos(a), site_distance * math.sin(a)

    (xb, yb), (xr, yr) = on_floor(start), on_floor(turned)
    assert math.hypot(xr - xb, yr - yb) == pytest.approx(5.53, abs=0.01)
    h = rules.rover_heading_rad(start, turned)
    assert on_floor(h) == (xr, yr)  # the frame the selector points in is the one the beam goes out in
