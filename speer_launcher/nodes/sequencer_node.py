"""`sequencer_node` (node `sequencer`, namespace /launcher): the launch sequence as one action.

ROS interface (names relative to /launcher unless absolute):
- action `sequencer/launch_bot` (speer_msgs/LaunchBot): one mission; feedback names each step;
  the result says which step failed and why, with every step's status and duration and the full
  record as JSON. Cancelling the goal is the operator abort. One mission at a time (a second goal
  is rejected).
- topic `sequencer/status` (speer_msgs/LauncherStatus) at 2 Hz and on every step.
- clients: `site_selector/select_site`, `rangefinder/measure`, `solve` (trajectory solver),
  `ground_link_node/upload_plan`, `ground_link_node/arm`, `ground_link_node/trim`,
  `aim/set_elevation` (then `aim_state.at_target`), `aim/release`, `aim/close_latch`, actions
  `preload/preload` and `spin/spin_up` (closed on the bot's gyro), services `preload/detension`,
  `spin/stop`; topics `exit_speed`, `/bot/flight_state`, `/bot/telemetry`, `/bot/imu`.
The steps, their checks and the abort rules are the pure core speer_launcher/mission/sequence.py;
this node only turns each step into its service/action call with the step's timeout (node clock,
so sim time in simulation) and polls the operator's cancel while it waits. The mission runs on a
thread of its own ("mission"; the action's callback awaits it), so it blocks no executor thread:
the replies it waits for arrive on the executor, single-threaded (the composed graph's
EventsExecutor) or not.
Parameters: config/sequencer.yaml (timeouts per step, tolerances, range samples, trim policy).
"""

from __future__ import annotations

import dataclasses
import json
import math
import threading
import time
from collections import deque
from typing import Any

import numpy as np
from rclpy.action import ActionClient, ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from speer_common.diagnostics import DiagnosticsPublisher
from speer_common.errors import StartupError
from speer_common.motor import load_motor
from speer_common.params import ParamSpec, declare
from speer_common.paths import config_dir
from speer_common.ros_time import now_s, s_to_sec_nanosec, stamp_to_s
from speer_common.sensor_head import bearing, load_sensor_head
from speer_common.trim import TrimPolicy
from speer_launcher.mission import preflight, rules
from speer_launcher.mission.convert import plan_from_msg, record_dict, site_from_msg, solution_from_msg
from speer_launcher.mission.ports import (
    ExitSpeedReading,
    OperatorAbortError,
    Plan,
    RangeReading,
    RefusedError,
    Site,
    SpinHeld,
    StepError,
    StepTimeoutError,
    TrackResult,
    TrimResult,
)
from speer_launcher.mission.sequence import DEFAULT_TIMEOUTS_S, STEPS, Sequencer, SequencerConfig
from speer_launcher.mission.vehicle import LOADERS, ROVERS

RELEASE_SETTLE_S = 1.0  # wall s the release waits for a held spin back at target before asking the aim node

PARAMS = (
    *(
        ParamSpec(
            f"timeout_{s}_s",
            DEFAULT_TIMEOUTS_S[s],
            f"s, timeout of step {s} (node clock)",
            min_value=0.1,
            max_value=3600.0,
        )
        for s in STEPS
    ),
    ParamSpec(
        "max_data_age_s",
        120.0,
        "s, range and plan older than this are stale at release",
        min_value=1.0,
        max_value=3600.0,
    ),
    ParamSpec("range_tolerance_m", 0.5, "m, measured range vs the site selector's: the least tolerance",
              min_value=0.01, max_value=10.0),
    ParamSpec("range_consistency_sigma", 4.0, "range check: sigmas of two pointings of the head (sensor head's "
              "pointing_sigma_rad at the site's elevation) allowed, when that is more than range_tolerance_m",
              min_value=1.0, max_value=20.0),
    ParamSpec("max_range_stddev_m", 0.3, "m, larger spread is not a steady target", min_value=0.001, max_value=10.0),
    ParamSpec(
        "range_samples", 20, "readings averaged by the rangefinder's measure service", min_value=1, max_value=1000
    ),
    ParamSpec("min_range_count", 5, "valid readings needed", min_value=1, max_value=1000),
    ParamSpec("max_bot_state_age_s", 3.0, "s, the bot's /bot/flight_state must be this fresh at release (armed, "
              "this plan)", min_value=0.1, max_value=60.0),
    ParamSpec("elevation_tolerance_rad", 0.0087, "rad, achieved vs planned elevation", min_value=1e-4, max_value=0.2),
    ParamSpec("compression_tolerance_m", 0.0005, "m, achieved vs planned compression", min_value=1e-5, max_value=0.01),
    ParamSpec("wheel_tolerance_frac", 0.01, "1, held vs planned wheel speed", min_value=1e-4, max_value=0.2),
    ParamSpec("gyro_rest_samples", 50, "bot gyro samples checked at rest before spin-up", min_value=5, max_value=10000),
    ParamSpec(
        "gyro_rest_max_radps",
        0.1,
        "rad/s, a resting bot's bias-corrected gyro must read below this",
        min_value=1e-4,
        max_value=1.0,
    ),
    ParamSpec("motor", "D12", "motor of the bots (for retime), name in config/motors or a .eng path"),
    ParamSpec("max_abs_trim_s", 0.150, "s, trims beyond this are not sent", min_value=0.0, max_value=2.0),
    ParamSpec(
        "trim_deadline_before_ignition_s",
        1.0,
        "s, a trim must reach the bot this long before ignition (a short coast: a share of it, speer_common/trim.py)",
        min_value=0.0,
        max_value=10.0,
    ),
    ParamSpec(
        "settle_after_landing_s", 2.0, "s, telemetry wait after the bot reports landed", min_value=0.0, max_value=600.0
    ),
    ParamSpec(
        "max_out_of_plane_m",
        0.05,
        "m, a site further off the launch plane needs the rover turned",
        min_value=0.0,
        max_value=10.0,
    ),
    ParamSpec(
        "rover_backend",
        "none",
        "who turns the rover: none (the operator, told by how much) or a registered backend (speer_sim: sim)",
        read_only=True,
    ),
    ParamSpec(
        "loader_backend",
        "none",
        "who sets the bot's loading attitude: none (the loader and the latch timing do it mechanically) "
        "or a registered backend (speer_sim: sim)",
        read_only=True,
    ),
    ParamSpec(
        "rover_turn_settle_s",
        1.0,
        "s, wait after commanding a rover turn before pointing the rangefinder",
        min_value=0.0,
        max_value=60.0,
    ),
    ParamSpec(
        "rover_azimuth_rad",
        0.0,
        "rad, the rover's heading at start (sim: the scenario's)",
        min_value=-7.0,
        max_value=7.0,
        read_only=True,
    ),
    ParamSpec("sensor_head_config", "", "sensor head YAML; empty = <config dir>/sensor_head.yaml", read_only=True),
    ParamSpec("shutdown_safing_timeout_s", 120.0, "s (wall), SIGINT/SIGTERM during a mission: the abort's safing "
              "may take this long (a detension is up to 90 s) before the process stops anyway", min_value=1.0,
              max_value=600.0, read_only=True),
    ParamSpec("preflight_nodes", list(preflight.LAUNCHER_NODES), "launcher nodes preflight expects on the graph "
              "and on /diagnostics", read_only=True),
    ParamSpec("preflight_wait_s", 20.0, "s, launch_bot waits this long for preflight to pass before it refuses "
              "(a graph just started: the first state, gyro and diagnostics arrive)", min_value=0.0, max_value=600.0),
    ParamSpec("preflight_max_age_s", 3.0, "s, a topic or diagnostic older than this is not evidence for preflight",
              min_value=0.5, max_value=60.0),
)


def bot_view(msg: Any) -> rules.BotStateView | None:
    """A /bot/flight_state message as the rules read it."""
    if msg is None:
        return None
    return rules.BotStateView(int(msg.state), int(msg.plan_id), bool(msg.inhibits.armed), stamp_to_s(msg.header.stamp),
                              str(msg.transition_reason), float(msg.ignition_time_s))


class RosPorts:
    """MissionPorts over ROS: each step a service/action call bounded by its timeout."""

    def __init__(self, node: SequencerNode) -> None:
        self.node = node
        self.goal_handle: Any = None
        self._clients: dict[str, Any] = {}
        self.plan_counter = 0
        self.trim_counter = 0
        self.release_time_s = math.nan
        self.site_id = 0
        self._safing = False
        self.arm_sent = False
        self.uploaded_checksum = ""  # the bot's checksum of the plan it verified at upload_plan

    # --- waiting --------------------------------------------------------------------------------
    def now(self) -> float:
        return now_s(self.node.get_clock())

    def cancelled(self) -> bool:
        """The operator's cancel, or a shutdown signal: either aborts the mission to safe."""
        return bool(self.node.shutdown_reason) or bool(
            self.goal_handle is not None and self.goal_handle.is_cancel_requested)

    def wait(self, done: Any, timeout_s: float, what: str) -> None:
        """Until done() or the timeout on the node clock (capped in wall time, should /clock stop)."""
        deadline = self.now() + timeout_s
        wall_deadline = time.monotonic() + 3.0 * timeout_s + 10.0
        event = threading.Event()
        while not done():
            if self.cancelled() and not self._safing:  # safing itself is never cancelled
                raise OperatorAbortError(f"{self.node.shutdown_reason or 'operator abort'} during {what}")
            if self.now() > deadline or time.monotonic() > wall_deadline:
                raise StepTimeoutError(f"{what}: no answer within {timeout_s:.1f} s")
            event.wait(0.01)

    def _client(self, kind: str, name: str, type_: Any) -> Any:
        if name not in self._clients:
            grp = self.node.cb_group
            self._clients[name] = (
                ActionClient(self.node, type_, name, callback_group=grp)
                if kind == "action"
                else self.node.create_client(type_, name, callback_group=grp)
            )
        return self._clients[name]

    def call(self, name: str, type_: Any, request: Any, timeout_s: float) -> Any:
        client = self._client("srv", name, type_)
        self.wait(client.service_is_ready, timeout_s, f"service {name} to appear")
        future = client.call_async(request)
        try:
            self.wait(future.done, timeout_s, f"service {name}")
        except StepError:
            client.remove_pending_request(future)
            raise
        return future.result()

    def goal(self, name: str, type_: Any, goal: Any, timeout_s: float) -> Any:
        client = self._client("action", name, type_)
        self.wait(client.server_is_ready, timeout_s, f"action {name} to appear")
        send = client.send_goal_async(goal)
        self.wait(send.done, timeout_s, f"action {name} to accept the goal")
        handle = send.result()
        if not handle.accepted:
            raise StepError(f"action {name} rejected the goal")
        result = handle.get_result_async()
        try:
            self.wait(result.done, timeout_s, f"action {name}")
        except StepError:
            cancel = handle.cancel_goal_async()
            end = time.monotonic() + 5.0
            while not cancel.done() and time.monotonic() < end:
                threading.Event().wait(0.01)
            raise
        return result.result().result

    # --- steps ----------------------------------------------------------------------------------
    def select_site(self, exclude_site_ids: list[int], timeout_s: float) -> Site:
        """The selector's best site, then the launch plane turned onto it: the launcher's azimuth is
        the rover's, so a site off the plane is reached by turning the rover about the tube exit
        (`rover_backend` sim: the world honours the turn; none: an off-plane site is refused)."""
        from speer_msgs.srv import SelectSite

        # the selector's map is registered at the heading the launcher started with; the heading now
        # is the rover's (a restarted sequencer's memory of its turns is gone, the rover's turn is not)
        turned = self.node.heading_now() - float(self.node.params["rover_azimuth_rad"])
        req = SelectSite.Request(exclude_site_ids=list(exclude_site_ids), heading_rad=turned)
        if self.node.goal_hint is not None:
            req.use_hint, req.hint = True, self.node.goal_hint
        res = self.call("site_selector/select_site", SelectSite, req, timeout_s)
        if not res.success:
            if "no acceptable site" in res.message:  # the selector answered: nothing in this pit qualifies
                raise RefusedError(f"no landing site: {res.message}")
            raise StepError(f"no landing site: {res.message}")
        site = site_from_msg(res.site, res.message if res.message != "ok" else "")
        why = self.node.site_why(res)
        turn = rules.rover_turn_rad(site.x_m, site.y_m, float(self.node.params["max_out_of_plane_m"]))
        if turn == 0.0:
            return dataclasses.replace(site, why=why)
        if not self.node.rover.can_turn:
            raise StepError(
                f"site {site.site_id} is {site.y_m:+.2f} m off the launch plane: turn the rover by "
                f"{math.degrees(turn):+.2f} deg toward it (rover_backend none)"
            )
        self.node.turn_rover(turn)
        # no heading feedback from the rover is modelled: give the turn its time before any beam goes
        # out (a reading taken mid-turn hits the floor beside the site: a false range inconsistency)
        settle_s = float(self.node.params["rover_turn_settle_s"])
        t_done = self.now() + settle_s
        self.wait(lambda: self.now() >= t_done, settle_s + 5.0, "the rover to finish its turn")
        x, y, z = rules.in_plane_after_turn(site.x_m, site.y_m, site.z_m)
        target = np.array([x, y, z])
        head = self.node.sensor_head
        try:
            pan, tilt = head.point_at(target)
        except ValueError as exc:
            raise StepError(f"site {site.site_id} after the turn cannot be pointed at: {exc}") from exc
        ray = target - head.rangefinder_origin(pan, tilt)
        az, el = bearing(ray)
        msg = site.msg
        msg.position.x, msg.position.y, msg.position.z = float(x), float(y), float(z)
        msg.azimuth_rad, msg.elevation_rad, msg.range_m = float(az), float(el), float(np.linalg.norm(ray))
        return dataclasses.replace(
            site_from_msg(msg), why=f"{why}; rover turned {math.degrees(turn):+.2f} deg to put it in the launch plane"
        )

    def measure_range(self, site: Site, timeout_s: float) -> RangeReading:
        """Point the beam at the chosen site and average N readings: the range the plan uses."""
        from speer_msgs.srv import MeasureRange

        n = int(self.node.params["range_samples"])
        req = MeasureRange.Request(
            samples=n,
            timeout_s=float(timeout_s),
            point=True,
            azimuth_rad=site.azimuth_rad,
            elevation_rad=site.elevation_rad,
            expected_range_m=site.range_m,
        )
        res = self.call("rangefinder/measure", MeasureRange, req, timeout_s + 1.0)
        if not res.success:
            raise StepError(f"rangefinder: {res.message}")
        p = res.point
        return RangeReading(float(res.mean_m), float(res.stddev_m), int(res.count), point=(p.x, p.y, p.z))

    def solve(self, site: Site, reading: RangeReading | None, timeout_s: float) -> Plan:
        from speer_msgs.srv import SolveLaunch

        msg = site.msg
        if reading is not None:
            msg.range_m, msg.range_stddev_m = reading.mean_m, reading.stddev_m
        else:  # a blind site keeps the map's position and height sigma; its bearing from the tube exit
            msg.azimuth_rad = math.atan2(msg.position.y, msg.position.x)
        if reading is not None and reading.point is not None:  # the measured point, through the sensor head's pose
            msg.position.x, msg.position.y, msg.position.z = reading.point
            # the solver reads azimuth_rad as the site's bearing from the tube exit (the launch plane)
            msg.azimuth_rad = math.atan2(reading.point[1], reading.point[0])
        req = SolveLaunch.Request(site=msg, auto_angle=True, commit=True)
        res = self.call("solve", SolveLaunch, req, timeout_s)
        if not res.success and not res.solution.reason:
            raise StepError(f"the solver refused the site as input: {res.message}")
        if not res.solution.feasible:
            return plan_from_msg(res.solution, 0)
        self.site_id = int(res.solution.site_id)
        if not res.success or not res.committed:
            raise StepError(f"solver did not commit the plan: {res.message}")
        self.plan_counter += 1
        return plan_from_msg(res.solution, self.plan_counter)

    def upload_plan(self, plan: Plan, timeout_s: float) -> str:
        from speer_msgs.srv import UploadPlan

        req = UploadPlan.Request(timeout_s=float(timeout_s))
        req.plan = self.node.ignition_plan(plan)
        res = self.call("ground_link_node/upload_plan", UploadPlan, req, timeout_s + 1.0)
        if not res.accepted:
            raise StepError(f"the bot refused the plan: {res.message}")
        if not res.plan_checksum or res.plan_checksum != res.expected_checksum:
            raise StepError(
                f"plan checksum mismatch: the bot holds {res.plan_checksum or '(none)'}, "
                f"the launcher sent {res.expected_checksum or '(unknown)'}"
            )
        self.uploaded_checksum = str(res.plan_checksum)
        return str(res.plan_checksum)[:16]

    def aim(self, plan: Plan, timeout_s: float) -> float:
        from speer_msgs.srv import SetElevation

        node = self.node
        node.aim_state = None
        req = SetElevation.Request(elevation_rad=plan.launch_angle_rad)
        res = self.call("aim/set_elevation", SetElevation, req, timeout_s)
        if not res.success:
            raise StepError(f"aim: {res.message}")
        tol = float(node.params["elevation_tolerance_rad"])

        def settled() -> bool:
            s = node.aim_state
            return s is not None and bool(s.at_target) and abs(s.target_elevation_rad - plan.launch_angle_rad) <= tol

        self.wait(settled, timeout_s, "the elevation servo to settle (aim_state.at_target)")
        if node.loader.sets_attitude:
            node.load_attitude(plan)
        return float(node.aim_state.elevation_rad)

    def preload(self, plan: Plan, timeout_s: float) -> float:
        from speer_msgs.action import Preload

        goal = Preload.Goal(
            target_kind=Preload.Goal.TARGET_MICROSTEPS,
            target_microsteps=int(plan.msg.stepper_target_microsteps),
            timeout_s=float(timeout_s),
        )
        res = self.goal("preload/preload", Preload, goal, timeout_s + 1.0)
        if not res.success:
            raise StepError(f"preload: {res.message}")
        return float(res.final_compression_m)

    def calibrate_gyro(self, timeout_s: float) -> None:
        """The bot's bias-corrected gyro at rest must stream and read near zero before spin-up."""
        node = self.node
        n = int(node.params["gyro_rest_samples"])
        with node.lock:
            node.gyro.clear()
        self.wait(lambda: len(node.gyro) >= n, timeout_s, f"{n} gyro samples from the bot (/bot/imu)")
        with node.lock:
            rates = list(node.gyro)[-n:]
        rules.gyro_at_rest(rates, float(node.params["gyro_rest_max_radps"]))

    def spin_up(self, plan: Plan, timeout_s: float) -> SpinHeld:
        from speer_msgs.action import SpinUp

        goal = SpinUp.Goal()
        goal.target_radps = [float(w) for w in plan.wheel_speeds_radps]
        goal.timeout_s = float(timeout_s)
        goal.use_bot_rate = True  # calibrate the bot's gyro at rest, then close on its body rate
        goal.require_bot_rate = True  # without the bot's rate the slip is unmeasured: abort, never guess
        # 3 s at rest: the rate stream arrives in link bursts, so a 1 s window can span too little
        goal.calibrate_s = 3.0
        res = self.goal("spin/spin_up", SpinUp, goal, timeout_s + 1.0)
        if not res.success:
            raise StepError(f"spin-up: {res.message}")
        self.node.spin_result = res
        return SpinHeld(
            (float(res.achieved_radps[0]), float(res.achieved_radps[1])),
            (float(res.setpoint_radps[0]), float(res.setpoint_radps[1])),
            bool(res.body_rate_used),
            float(res.rate_error_rel),
            float(res.direction_error_rad),
        )

    def arm(self, plan: Plan, timeout_s: float) -> None:
        from speer_msgs.srv import ArmBot

        req = ArmBot.Request(arm=True, plan_id=plan.plan_id, timeout_s=float(timeout_s))
        self.arm_sent = True  # from here the bot may be armed, whatever the reply says
        res = self.call("ground_link_node/arm", ArmBot, req, timeout_s + 1.0)
        if not res.accepted:
            raise StepError(f"the bot did not arm: {res.message}")
        problem = rules.arm_ack_problem(str(res.plan_checksum), self.uploaded_checksum)
        if problem:
            raise StepError(problem)

    def check_armed(self, plan: Plan) -> None:
        """A fresh /bot/flight_state saying armed for this plan. The arm ack can arrive before the
        state packet the bot sends at its ARMED transition, so wait for one (at most 2 s)."""
        limit = float(self.node.params["max_bot_state_age_s"])

        def why_not() -> str | None:
            return rules.armed_for_plan(bot_view(self.node.bot_state), plan.plan_id, self.now(), limit)

        try:
            self.wait(lambda: why_not() is None, 2.0, "a bot state saying armed")
        except StepTimeoutError:
            raise StepError(why_not() or "the bot's armed state went away: not releasing") from None

    def latch_opened(self) -> float | None:
        """The aim node's latched state, up to 1 s fresh after the failed call: open means released."""
        node = self.node
        node.aim_state = None
        end = time.monotonic() + 1.0
        while node.aim_state is None and time.monotonic() < end:
            threading.Event().wait(0.02)
        s = node.aim_state
        if s is None or bool(s.latch_closed):
            return None
        self.release_time_s = self.now()
        return self.release_time_s

    def release(self, timeout_s: float) -> float:
        """The aim node opens the latch only if preload, spin and elevation match the committed plan;
        its typed reply carries the release instant (node clock)."""
        from speer_msgs.srv import Release

        # a held spin dips out of its tolerance for a tick now and then (gyro noise on the rate check):
        # give it a moment to be at target again, as the elevation is waited for; the aim node judges
        seen = self.node.pf_seen

        def spin_at_target() -> bool:
            w = seen.get("wheels")
            return w is not None and w.fields.get("phase") == "holding" and bool(w.fields.get("at_target"))

        deadline = time.monotonic() + RELEASE_SETTLE_S
        while not spin_at_target() and time.monotonic() < deadline and not self.cancelled():
            threading.Event().wait(0.02)
        res = self.call("aim/release", Release, Release.Request(), timeout_s)
        if not res.released:
            raise StepError(f"release {res.message}")
        self.release_time_s = stamp_to_s(res.release_stamp)
        return self.release_time_s

    def exit_speed(self, plan: Plan, timeout_s: float) -> ExitSpeedReading:
        node = self.node
        t_release = self.release_time_s
        self.wait(
            lambda: node.exit_reading is not None and node.exit_reading[0] >= t_release - 0.5,
            timeout_s,
            "the exit-speed reading of this launch (exit_speed)",
        )
        assert node.exit_reading is not None
        _t, msg = node.exit_reading
        return ExitSpeedReading(
            bool(msg.valid), float(msg.speed_mps), float(msg.sigma_mps), str(msg.source), str(msg.reason)
        )

    def uplink_trim(self, plan: Plan, reading: ExitSpeedReading, timeout_s: float) -> TrimResult:
        from speer_msgs.msg import IgnitionTrim
        from speer_msgs.srv import SendTrim

        from speer_launcher.mission.retime_plan import retime_plan

        node = self.node
        assert node.exit_reading is not None
        separation_s = node.exit_reading[0]
        now = self.now() - separation_s
        # in the air the plan was made in (the message carries it), on the sequencer's motor file
        r = retime_plan(
            plan.msg,
            node.motor,
            reading.speed_mps,
            now,
            exit_speed_sigma_mps=reading.sigma_mps,
            policy=node.trim_policy,
        )
        if not r.accepted:
            return TrimResult(False, False, r.trim_s, r.planned_ignition_time_s, r.reason)
        self.trim_counter += 1
        trim = IgnitionTrim(
            plan_id=plan.plan_id,
            counter=self.trim_counter,
            ignition_time_s=r.ignition_time_s,
            trim_s=r.trim_s,
            sigma_s=r.sigma_s,
        )
        trim.stamp = node.get_clock().now().to_msg()
        res = self.call(
            "ground_link_node/trim", SendTrim, SendTrim.Request(trim=trim, timeout_s=timeout_s), timeout_s + 1.0
        )
        return TrimResult(True, bool(res.accepted), r.trim_s, r.ignition_time_s, str(res.message))

    def track(self, plan: Plan, timeout_s: float) -> TrackResult:
        node = self.node

        self.wait(lambda: rules.is_final(bot_view(node.bot_state)), timeout_s,
                  "the bot to report its landing (/bot/flight_state)")
        # after landing the link repairs its gaps: wait for every APID to report nothing missing
        settle = float(node.params["settle_after_landing_s"])
        t_min, t_max = self.now() + settle, self.now() + 5.0 * settle + 5.0
        event = threading.Event()
        while not self.cancelled():
            now = self.now()
            with node.lock:
                repaired = node.telemetry_count > 0 and node.telemetry_lost == 0
            if now >= t_max or (now >= t_min and repaired):
                break
            event.wait(0.02)
        view = bot_view(node.bot_state)
        assert view is not None  # final above
        with node.lock:
            received, lost = node.telemetry_count, node.telemetry_lost
        return rules.track_outcome(view, received, lost)

    # --- safing ----------------------------------------------------------------------------------
    def _safe_call(self, what: str, name: str, type_: Any, request: Any, timeout_s: float = 30.0) -> str:
        """One safing action. It runs to its end even when the operator's cancel is what aborted the
        mission: a cancel stops the mission, never the making safe."""
        self._safing = True
        try:
            res = self.call(name, type_, request, timeout_s)
        except StepError as exc:
            return f"{what} FAILED ({exc})"
        finally:
            self._safing = False
        ok = bool(getattr(res, "success", getattr(res, "accepted", False)))
        return f"{what}: {res.message}" if ok else f"{what} FAILED ({res.message})"

    def stop_wheels(self) -> str:
        from std_srvs.srv import Trigger

        return self._safe_call("wheels stopped", "spin/stop", Trigger, Trigger.Request())

    def detension(self) -> str:
        from std_srvs.srv import Trigger

        return self._safe_call("spring detensioned", "preload/detension", Trigger, Trigger.Request(), 90.0)

    def disarm(self) -> str:
        """Always sent. Unconfirmed (the link is down, the bot does not know our key) it is a failure if
        an arm was sent this mission or the bot's last state says armed (an arm from before a restart);
        a bot never sent an arm and not seen armed cannot be armed (its core arms only on an
        authenticated command), so it is safe without the ack."""
        from speer_msgs.srv import ArmBot

        out = self._safe_call(
            "bot disarmed", "ground_link_node/arm", ArmBot, ArmBot.Request(arm=False, timeout_s=5.0), 10.0
        )
        last = bot_view(self.node.bot_state)
        if "FAILED" in out and last is not None and last.armed:
            # whoever armed it (a mission before a restart), the bot says armed: a failure, never "never armed"
            return out + f"; the bot's last state says ARMED (plan {last.plan_id})"
        if "FAILED" in out and not self.arm_sent:
            return out.replace("bot disarmed FAILED", "bot never armed (no arm was sent; disarm unconfirmed:", 1) + ")"
        return out

    def close_latch(self) -> str:
        from std_srvs.srv import Trigger

        return self._safe_call("latch closed", "aim/close_latch", Trigger, Trigger.Request())


class SequencerNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("sequencer", **kwargs)
        from sensor_msgs.msg import Imu
        from speer_msgs.action import LaunchBot
        from speer_msgs.msg import AimState, BotFlightState, BotTelemetry, ExitSpeed, LauncherStatus

        self.params = declare(self, PARAMS)
        try:
            self.motor = load_motor(str(self.params["motor"]), config_dir() / "motors")
        except ValueError as exc:
            raise StartupError(f"sequencer motor: {exc}") from exc
        try:
            self.sensor_head = load_sensor_head(str(self.params["sensor_head_config"]) or None)
        except ValueError as exc:
            raise StartupError(f"sequencer sensor head: {exc}") from exc
        self.rover_azimuth_rad = float(self.params["rover_azimuth_rad"])
        self.cb_group = ReentrantCallbackGroup()
        self.lock = threading.Lock()
        self.diagnostics = DiagnosticsPublisher(self, "sequencer", "sequencer")
        self.diagnostics.health.ok("idle")
        self.ports = RosPorts(self)
        self.running = False
        self.shutdown_reason = ""  # set by a shutdown signal: the running mission aborts to safe
        self.safe_shutdown_timeout_s = float(self.params["shutdown_safing_timeout_s"])
        self.last_result: Any = None
        self.goal_hint: Any = None
        self.exit_reading: tuple[float, Any] | None = None
        self.bot_state: Any = None
        self.aim_state: Any = None
        self._aim_state_received_s = -math.inf
        self._bot_state_received_s = -math.inf
        self.spin_result: Any = None
        self.gyro: deque[tuple[float, float, float]] = deque(maxlen=20000)
        self.telemetry_count = 0
        self.telemetry_lost = 0
        self.telemetry_missing: dict[int, int] = {}
        self.launches = 0
        self.aborts = 0
        self.step = ""
        self.detail = ""
        self._Status = LauncherStatus
        self.status_pub = self.create_publisher(LauncherStatus, "sequencer/status", 10)
        self.rover = ROVERS.create(str(self.params["rover_backend"]), node=self)
        self.loader = LOADERS.create(str(self.params["loader_backend"]), node=self)
        self.create_subscription(ExitSpeed, "exit_speed", self.on_exit_speed, 10, callback_group=self.cb_group)
        self.create_subscription(
            BotFlightState, "/bot/flight_state", self.on_bot_state, 10, callback_group=self.cb_group
        )
        self.create_subscription(BotTelemetry, "/bot/telemetry", self.on_telemetry, 50, callback_group=self.cb_group)
        self.create_subscription(Imu, "/bot/imu", self.on_imu, 200, callback_group=self.cb_group)
        self.create_subscription(AimState, "aim_state", self.on_aim_state, 10, callback_group=self.cb_group)
        self.action = ActionServer(
            self,
            LaunchBot,
            "sequencer/launch_bot",
            execute_callback=self.execute_on_thread,
            goal_callback=self.on_goal,
            cancel_callback=lambda _g: CancelResponse.ACCEPT,
            callback_group=self.cb_group,
        )
        self.timer = self.create_timer(0.5, self.publish_status, callback_group=self.cb_group)
        self._setup_preflight()

    # --- shutdown ---------------------------------------------------------------------------------
    def safe_shutdown(self, reason: str, deadline_monotonic: float) -> str:
        """A shutdown signal: a mission before release aborts and runs the abort's safing (every action
        attempted, each logged); after release it stops the wheels and closes the latch, never disarms.
        Waits (bounded) for the mission thread to finish that; returns what it did."""
        self.shutdown_reason = reason
        if not self.running:
            return "sequencer: no mission running"
        self.get_logger().warning(f"{reason}: aborting the mission to safe")
        while self.running and time.monotonic() < deadline_monotonic:
            threading.Event().wait(0.05)
        res = self.last_result
        if self.running or res is None:
            return f"sequencer: safing still running at the bound ({reason}); each node now safes its own device"
        text = f"sequencer: mission {res.outcome} ({res.reason}); safing: {'; '.join(res.safing) or 'none'}"
        self.get_logger().warning(text)
        return text

    # --- preflight -------------------------------------------------------------------------------
    def _setup_preflight(self) -> None:
        """The inputs preflight judges (speer_launcher/mission/preflight.py) and its service."""
        from diagnostic_msgs.msg import DiagnosticArray
        from speer_msgs.msg import PreloadState, WheelState
        from speer_msgs.srv import Preflight

        self.pf_seen: dict[str, preflight.Seen] = {}
        self.pf_diag: dict[str, preflight.Diag] = {}
        self.pf_bot_rate_s: float | None = None
        self.create_subscription(PreloadState, "preload_state", self.on_pf_preload, 10, callback_group=self.cb_group)
        self.create_subscription(WheelState, "wheel_state", self.on_pf_wheels, 10, callback_group=self.cb_group)
        self.create_subscription(DiagnosticArray, "/diagnostics", self.on_pf_diagnostics, 50,
                                 callback_group=self.cb_group)
        self.create_service(Preflight, "sequencer/preflight", self.on_preflight, callback_group=self.cb_group)

    def on_pf_preload(self, msg: Any) -> None:
        self.pf_seen["preload"] = preflight.Seen(self.ports.now(), {
            "state": int(msg.state), "compression_m": float(msg.compression_m), "message": str(msg.message)})

    def on_pf_wheels(self, msg: Any) -> None:
        self.pf_seen["wheels"] = preflight.Seen(self.ports.now(), {
            "speeds": [float(v) for v in msg.speed_radps], "feedback_valid": bool(msg.feedback_valid),
            "phase": str(msg.phase), "fault": bool(msg.fault), "message": str(msg.message),
            "at_target": bool(msg.at_target)})

    def on_pf_diagnostics(self, msg: Any) -> None:
        now = self.ports.now()
        for st in msg.status:
            node = str(st.name).split(":", 1)[0].strip()
            level = st.level[0] if isinstance(st.level, bytes | bytearray) else int(st.level)
            self.pf_diag[node] = preflight.Diag(int(level), str(st.message), {kv.key: kv.value for kv in st.values},
                                                now)

    def preflight_snapshot(self, mission_running: bool) -> preflight.Snapshot:
        ns = self.get_namespace().rstrip("/")
        on_graph = [n for n, space in self.get_node_names_and_namespaces() if space.rstrip("/") == ns]
        on_graph.append(self.get_name())
        now = self.ports.now()
        bot = None
        view = bot_view(self.bot_state)
        if view is not None:
            bot = preflight.Seen(self._bot_state_received_s,
                                 {"state": view.state, "armed": view.armed, "plan_id": view.plan_id})
        aim = None
        if self.aim_state is not None:
            aim = preflight.Seen(self._aim_state_received_s, {"latch_closed": bool(self.aim_state.latch_closed)})
        return preflight.Snapshot(
            now_s=now, expected_nodes=list(self.params["preflight_nodes"]), nodes_on_graph=on_graph,
            diagnostics=dict(self.pf_diag), preload=self.pf_seen.get("preload"), wheels=self.pf_seen.get("wheels"),
            aim=aim, bot=bot, bot_rate_s=self.pf_bot_rate_s, mission_running=mission_running)

    def run_preflight(self, mission_running: bool) -> list[preflight.Check]:
        cfg = preflight.PreflightConfig(max_age_s=float(self.params["preflight_max_age_s"]))
        return preflight.evaluate(self.preflight_snapshot(mission_running), cfg)

    def on_preflight(self, _req: Any, resp: Any) -> Any:
        checks = self.run_preflight(self.running)
        resp.go = preflight.go(checks)
        resp.names = [c.name for c in checks]
        resp.passed = [c.go for c in checks]
        resp.reasons = [c.reason for c in checks]
        resp.summary = preflight.summary(checks)
        self.diagnostics.health.count("preflights")
        self.diagnostics.health.set_value("last_preflight", resp.summary[:300])
        return resp

    def gate_preflight(self) -> list[preflight.Check] | None:
        """launch_bot's gate: wait (bounded) for every check but no_mission_running (this goal is the
        mission) to pass; None when they do, else the checks as they stood at the deadline."""
        t0 = time.monotonic()
        deadline = t0 + float(self.params["preflight_wait_s"])
        waited_for: set[str] = set()
        while True:
            checks = [c for c in self.run_preflight(False) if c.name != "no_mission_running"]
            if preflight.go(checks):
                if waited_for:  # what held the start, for the operator (and the suite's budget)
                    self.get_logger().info(f"preflight: go after {time.monotonic() - t0:.1f} s "
                                           f"(waited for {', '.join(sorted(waited_for))})")
                return None
            waited_for.update(c.name for c in checks if not c.go)
            if time.monotonic() >= deadline or self.ports.cancelled():
                return checks
            threading.Event().wait(0.2)

    def load_attitude(self, plan: Plan) -> None:
        """The loader puts the bot in the wheels in the plan's loading attitude (speer_common/loading.py);
        the wheels spin it from there and the latch releases it."""
        from speer_common.loading import plan_loading_attitude

        q = plan_loading_attitude(solution_from_msg(plan.msg))
        self.loader.load((float(q[0]), float(q[1]), float(q[2]), float(q[3])))
        self.get_logger().info(f"loader: bot in the plan's attitude (w, x, y, z) {[round(float(c), 4) for c in q]}")

    def heading_now(self) -> float:
        """The rover's heading (terrain frame): its report when it gives one, else the one kept here."""
        heading = rules.rover_heading_rad(self.rover_azimuth_rad, self.rover.heading_rad())
        if heading != self.rover_azimuth_rad:
            self.get_logger().warning(
                f"the rover stands at heading {heading:.4f} rad, not {self.rover_azimuth_rad:.4f} rad as kept here "
                "(a restart on a turned rover): the launch frame is built on the rover's"
            )
            self.rover_azimuth_rad = heading
        return heading

    def turn_rover(self, turn_rad: float) -> None:
        """The rover turns by turn_rad (its heading is kept here too: a rover may report none)."""
        self.rover_azimuth_rad += turn_rad
        self.rover.turn_to(self.rover_azimuth_rad)
        self.get_logger().info(
            f"rover turned {math.degrees(turn_rad):+.2f} deg (heading {self.rover_azimuth_rad:.4f} rad)"
        )

    def site_why(self, res: Any) -> str:
        """Why this site: its score and what the selector rejected around it."""
        rejects = ", ".join(f"{n} {r}" for r, n in zip(res.reject_reasons, res.reject_counts, strict=False) if n)
        return f"best score {res.site.score:.2f} of the candidates" + (f"; rejected: {rejects}" if rejects else "")

    @property
    def trim_policy(self) -> TrimPolicy:
        return TrimPolicy(
            max_abs_trim_s=float(self.params["max_abs_trim_s"]),
            deadline_before_ignition_s=float(self.params["trim_deadline_before_ignition_s"]),
        )

    def config(self) -> SequencerConfig:
        p = self.params
        return SequencerConfig(
            timeouts_s={s: float(p[f"timeout_{s}_s"]) for s in STEPS},
            max_data_age_s=float(p["max_data_age_s"]),
            range_tolerance_m=float(p["range_tolerance_m"]),
            range_consistency_sigma=float(p["range_consistency_sigma"]),
            pointing_sigma_rad=float(self.sensor_head.pointing_sigma_rad),
            max_range_stddev_m=float(p["max_range_stddev_m"]),
            min_range_count=int(p["min_range_count"]),
            elevation_tolerance_rad=float(p["elevation_tolerance_rad"]),
            compression_tolerance_m=float(p["compression_tolerance_m"]),
            wheel_tolerance_frac=float(p["wheel_tolerance_frac"]),
        )

    def ignition_plan(self, plan: Plan) -> Any:
        """The bot's IgnitionPlan from the committed solution, by the shared rule
        (speer_common/ignition_plan.py: the bot-side thresholds derived from the plan), with the
        loading attitude the loader is given (plan_loading_attitude, load_attitude): the bot's
        attitude estimate starts from it at its gyro calibration."""
        from speer_msgs.msg import IgnitionPlan

        from speer_common.ignition_plan import PlanError
        from speer_common.loading import upload_plan

        try:
            ip = upload_plan(solution_from_msg(plan.msg), plan.plan_id)
        except PlanError as exc:
            raise StepError(f"the plan cannot be flown by the bot: {exc}") from exc
        msg = IgnitionPlan()
        for key, value in ip.to_dict().items():
            setattr(msg, key, value)
        return msg

    # --- subscriptions ---------------------------------------------------------------------------
    def on_exit_speed(self, msg: Any) -> None:
        t = stamp_to_s(msg.header.stamp)
        self.exit_reading = (t, msg)

    def on_aim_state(self, msg: Any) -> None:
        self.aim_state = msg
        self._aim_state_received_s = self.ports.now()

    def on_bot_state(self, msg: Any) -> None:
        self.bot_state = msg
        self._bot_state_received_s = self.ports.now()

    def on_telemetry(self, msg: Any) -> None:
        with self.lock:
            self.telemetry_count += 1
            self.telemetry_missing[int(msg.apid)] = int(msg.packets_lost)  # still missing now, per APID
            self.telemetry_lost = sum(self.telemetry_missing.values())

    def on_imu(self, msg: Any) -> None:
        w = msg.angular_velocity
        self.pf_bot_rate_s = self.ports.now()
        with self.lock:
            self.gyro.append((float(w.x), float(w.y), float(w.z)))

    # --- action ----------------------------------------------------------------------------------
    def on_goal(self, goal: Any) -> GoalResponse:
        if self.shutdown_reason:
            self.get_logger().warning(f"launch_bot goal rejected: shutting down ({self.shutdown_reason})")
            return GoalResponse.REJECT
        if self.running:
            self.get_logger().warning("launch_bot goal rejected: a mission is running")
            return GoalResponse.REJECT
        self.running = True
        return GoalResponse.ACCEPT

    async def execute_on_thread(self, goal_handle: Any) -> Any:
        """The action's callback: execute() on the mission thread, awaited here. Why a thread: the
        mission waits (step timeouts, the bot's flight) for replies that other callbacks deliver,
        and a single-threaded executor would deliver none while a callback of its own blocks."""
        from speer_common.composed_executor import run_in_thread

        return await run_in_thread(self, self.execute, goal_handle, name="mission")

    def execute(self, goal_handle: Any) -> Any:
        from speer_msgs.action import LaunchBot
        from speer_msgs.msg import MissionStep

        goal = goal_handle.request
        self.goal_hint = goal.hint if goal.use_hint else None
        self.ports.goal_handle = goal_handle
        self.ports.arm_sent = False  # per mission
        self.exit_reading = None

        def on_step(name: str, index: int, detail: str) -> None:
            self.step, self.detail = name, detail
            fb = LaunchBot.Feedback(step=name, step_index=index, step_count=len(STEPS), detail=detail[:500])
            goal_handle.publish_feedback(fb)
            self.get_logger().info(f"[{index + 1}/{len(STEPS)}] {name}: {detail}")
            self.publish_status()

        try:
            res = self._refused_by_preflight()
            if res is None:
                seq = Sequencer(
                    self.ports, self.config(), now=self.ports.now, on_step=on_step, cancelled=self.ports.cancelled
                )
                res = seq.run(exclude_site_ids=list(goal.exclude_site_ids), dry_run=bool(goal.dry_run))
        finally:
            self.last_result = locals().get("res")
            self.running = False
            self.ports.goal_handle = None
        self.launches += int(res.released)
        self.aborts += int(res.outcome == "aborted")
        self.step, self.detail = "", res.reason or res.outcome
        out = LaunchBot.Result(
            success=res.success, outcome=res.outcome, failed_step=res.failed_step, message=res.reason or "ok"
        )
        out.steps = [
            MissionStep(
                name=s.name, status=s.status, started_s=s.started_s, duration_s=s.duration_s, detail=s.detail[:500]
            )
            for s in res.steps
        ]
        if res.site is not None and res.site.msg is not None:
            out.site = res.site.msg
        if res.plan is not None and res.plan.msg is not None:
            out.solution = res.plan.msg
        if res.released:
            out.release_stamp.sec, out.release_stamp.nanosec = s_to_sec_nanosec(res.release_time_s)
        record = record_dict(res)
        # the launcher's turn since start at this launch: where its frames go in the selector's map
        record["heading_rad"] = self.rover_azimuth_rad - float(self.params["rover_azimuth_rad"])
        out.record_json = json.dumps(record)
        if res.outcome == "landed" or (res.failed_step == "" and res.outcome == "aborted" and goal.dry_run):
            goal_handle.succeed()
        elif goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        h = self.diagnostics.health
        h.count(f"outcome_{res.outcome}")
        if res.outcome == "landed":
            h.ok(f"last mission landed (site {res.site.site_id if res.site else 0})")
        else:
            h.warn(f"last mission {res.outcome}: {res.reason}")
        self.publish_status()
        return out

    def _refused_by_preflight(self) -> Any:
        """A MissionResult refusing the mission when preflight fails (nothing moved), else None."""
        from speer_launcher.mission.sequence import MissionResult, StepRecord

        t0 = self.ports.now()
        failed = self.gate_preflight()
        if failed is None:
            return None
        why = preflight.summary(failed)
        self.get_logger().warning(f"launch_bot refused by preflight: {why}")
        self.diagnostics.health.count("preflight_refusals")
        rec = StepRecord("preflight", "failed", t0, self.ports.now() - t0, why)
        return MissionResult("refused", "preflight", f"preflight: {why}", [rec], [], released=False)

    def publish_status(self) -> None:
        st = self._Status()
        st.header.stamp = self.get_clock().now().to_msg()
        st.phase = _phase(self._Status, self.step, self.running)
        st.detail = f"{self.step}: {self.detail}" if self.step else self.detail
        st.launches, st.aborts = self.launches, self.aborts
        st.solution_age_s = st.range_age_s = math.inf
        self.status_pub.publish(st)


def _phase(status: Any, step: str, running: bool) -> int:
    if not running:
        return int(status.PHASE_IDLE)
    table = {
        "select_site": status.PHASE_IDLE,
        "measure_range": status.PHASE_SITE_SELECTED,
        "solve": status.PHASE_SITE_SELECTED,
        "upload_plan": status.PHASE_SOLVED,
        "aim": status.PHASE_PLAN_UPLOADED,
        "preload": status.PHASE_PRELOADING,
        "calibrate_gyro": status.PHASE_SPINNING,
        "spin_up": status.PHASE_SPINNING,
        "arm": status.PHASE_READY,
        "release": status.PHASE_READY,
    }
    return int(table.get(step, status.PHASE_LAUNCHED))


def main(args: list[str] | None = None) -> int:
    from speer_common.node_main import run_node

    return run_node(SequencerNode, args, threads=4)
