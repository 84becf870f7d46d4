"""The sequencer's safety rules, as pure functions the ROS node only feeds (no rclpy, no clock).

Each rule returns or raises what the mission reports; the node (sequencer_node.RosPorts) gathers
the inputs from its topics and services and applies them. Kept here so every rule is unit-tested
with plain values, and the same rule serves the node and any replay of a mission's log.

- `gyro_at_rest`: the bot's bias-corrected gyro at rest in the tube must read near zero (its bias
  was calibrated and nothing moves it) before the spin-up closes its loop on that rate.
- `arm_ack_problem`: the bot must arm for the plan whose checksum was verified at upload.
- `armed_for_plan`: release needs a bot state that is fresh, armed and for this plan.
- `is_final` / `track_outcome`: when the bot's flight is over and what it says about it.
- `rover_turn_rad` / `in_plane_after_turn`: the rover turn that puts a site in the launch plane.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from speer_common import bot_state
from speer_common.bot_state import BotState
from speer_launcher.mission.ports import StepError, TrackResult


@dataclass(frozen=True)
class BotStateView:
    """What a /bot/flight_state message says, as the rules need it."""

    state: int
    plan_id: int
    armed: bool
    stamp_s: float  # the message's header stamp (launcher clock)
    transition_reason: str = ""
    ignition_time_s: float = math.nan


def gyro_at_rest(rates_radps: Sequence[Sequence[float]], limit_radps: float) -> float:
    """The mean rate's norm; StepError when it is above the limit (or when there are no samples)."""
    if not rates_radps:
        raise StepError("no gyro samples from the bot to check at rest")
    n = len(rates_radps)
    mean = [sum(float(r[i]) for r in rates_radps) / n for i in range(3)]
    norm = math.sqrt(sum(m * m for m in mean))
    if not math.isfinite(norm) or norm > limit_radps:
        raise StepError(f"bot gyro at rest reads {norm:.4f} rad/s > {limit_radps:.4f} rad/s: "
                        "bias not calibrated or the bot is moving")
    return norm


def arm_ack_problem(ack_checksum: str, uploaded_checksum: str) -> str | None:
    """Why an accepted arm must still stop the mission: armed for a plan other than the one verified."""
    if not uploaded_checksum or ack_checksum != uploaded_checksum:
        return (f"the bot armed for plan checksum {ack_checksum[:16] or '(none)'}, "
                f"not the uploaded {uploaded_checksum[:16] or '(none)'}")
    return None


def armed_for_plan(s: BotStateView | None, plan_id: int, now_s: float, max_age_s: float) -> str | None:
    """None when `s` is a state no older than max_age_s saying armed for plan_id; else why not."""
    if s is None:
        return "no /bot/flight_state from the bot: not releasing"
    age = now_s - s.stamp_s
    if age <= max_age_s and s.armed and int(s.plan_id) == int(plan_id):
        return None
    return (f"the bot is not armed for plan {plan_id} (last state {BotState.name_of(s.state)}, {age:.1f} s old, "
            f"plan {int(s.plan_id)}, armed {s.armed}: {s.transition_reason}): not releasing")


def is_final(s: BotStateView | None) -> bool:
    """The bot's flight is over: landed (or doing science) or made safe for good."""
    return s is not None and (int(s.state) in bot_state.LANDED or int(s.state) in bot_state.FINAL_BAD)


def track_outcome(s: BotStateView, received: int, lost: int) -> TrackResult:
    name = BotState.name_of(s.state)
    landed = int(s.state) in bot_state.LANDED
    return TrackResult(name, int(s.state) in bot_state.IGNITED, landed, float(s.ignition_time_s), int(received),
                       int(lost), "" if landed else f"final state {name}")


def rover_turn_rad(site_x_m: float, site_y_m: float, max_out_of_plane_m: float) -> float:
    """The rover turn (about +z, REP 103: counter-clockwise positive, about the tube exit) that puts
    a site at (x, y) of the launch frame into the launch plane; 0 when it is within
    `max_out_of_plane_m` of it already (the solver flies a plane: a site off it is missed by y)."""
    if not (math.isfinite(site_x_m) and math.isfinite(site_y_m)):
        raise StepError(f"site position ({site_x_m!r}, {site_y_m!r}) m is not a number")
    if abs(site_y_m) <= max_out_of_plane_m:
        return 0.0
    return math.atan2(site_y_m, site_x_m)


def in_plane_after_turn(site_x_m: float, site_y_m: float, site_z_m: float) -> tuple[float, float, float]:
    """Where the site is in the launch frame once the rover turned onto it: same distance, y = 0."""
    return math.hypot(site_x_m, site_y_m), 0.0, site_z_m


def rover_heading_rad(believed_rad: float, reported_rad: float | None) -> float:
    """The rover's heading (terrain frame) the launch frame is built on: the rover's own report when it
    gives one, else the heading the sequencer last commanded (or configured at start). A launcher
    restarted on a rover it had turned otherwise takes the start heading for the turned one: the
    selector's beam, pointed in the frame it believes, ranges the floor beside the site it reports."""
    if reported_rad is not None and math.isfinite(reported_rad):
        return float(reported_rad)
    return float(believed_rad)
