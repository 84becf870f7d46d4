"""`ground_link_node` (namespace /launcher): the launcher's end of the LTE link to the bot.

A thin rclpy shell over `speer_launcher.link.ground.GroundLink` (UDP, CCSDS Space Packets, HMAC-
SHA256 commands, CFDP class 2 files; see speer_common/link). It polls the link every
`poll_period_s`, republishes what the bot sends, and signs and sends the commands it is asked for.

Publishes (absolute names):
- `/bot/telemetry` (speer_msgs/BotTelemetry): every state, IMU and rate packet exactly once, live
  or repaired later (repairs arrive out of order; `sequence_count` and `bot_time_s` place them;
  `packets_lost` = packets on that APID still missing now). header.stamp: ground receive time.
- `/bot/flight_state` (speer_msgs/BotFlightState): live state packets only (a repaired one is
  history and would step the state back). header.stamp: receive time.
- `/bot/imu` (sensor_msgs/Imu, frame "bot", body axes, rad/s): the bias-corrected gyro-rate stream
  the bot sends in the tube, the spin loop's input (linear_acceleration_covariance[0] = -1: not
  measured). `/bot/imu_raw` (sensor_msgs/Imu, rad/s and m/s^2): the live raw IMU samples (gyro not
  bias-corrected: the imu_tools data_raw convention). Two topics, because a consumer that averages
  the gyro must never mix corrected and uncorrected samples. Both are stamped with the sample's
  *measurement* time mapped onto this node's clock (speer_common/link/clock_map.py: bot stamp +
  the minimum of arrival - stamp over the last `clock_window_s`), not its arrival: the link's
  latency bursts do not move the stamps. No orientation (covariance[0] = -1).
- `/bot/image` (sensor_msgs/Image, bgr8, frame "bot_<camera>"): each camera JPEG delivered by CFDP,
  decoded with OpenCV, once. Other files (the flight log, the flight's IMU record) are only written to
  `download_dir`, each bot's under `bot<bot_id>/` (bots number their frames from cam0_000000 each); CFDP
  writes a file in place as it arrives, so the receiver lists each whole (checksum-verified) file as
  `<name> <bytes>` in that folder's `received.txt` (speer_common/link/files.py): what a reader may take.
- `/diagnostics`: link health: age of the last packet, counters (received, repaired, duplicates
  dropped, CRC/malformed/forged refusals here, the bot's own refusal counts from its heartbeat),
  missing packets per APID, files, key in use ("TEST key (sim only)" for the committed sim key), its
  fingerprint and whether it is the test key, the bot's boot number and reboots seen.

Services (each signs with a fresh counter, resends until the bot's signed ack, at most `timeout_s`
of the request or `ack_timeout_s`; on timeout accepted=false and the message says so: the bot may
or may not have executed it, and the counter it carried can never be replayed later):
- `~/upload_plan` (speer_msgs/UploadPlan): IgnitionPlan -> accepted, message, the plan checksum the
  bot computed of what it holds, and the launcher's own checksum of what it sent.
- `~/arm` (speer_msgs/ArmBot): arm=true arms for plan_id, arm=false disarms -> accepted, message,
  the inhibits from the ack (armed) and the latest state packet (the others).
- `~/trim` (speer_msgs/SendTrim): IgnitionTrim (times from separation) -> accepted, message.
- `~/new_bot` (std_srvs/Trigger): the operator loaded another bot (a campaign): the last bot's
  telemetry counts, heartbeat counter, pending commands and clock map are forgotten, and the link
  key becomes the one of the bot_id parameter (set it first: each bot has its own derived key). Only ever an
  operator action: a packet can never reset the session (a replayed heartbeat would).

Parameters: key_file (relative = config dir; config/link.yaml says which key is which), allow_test_key,
real_backends (set by bringup: the launcher's non-sim backends; with any, the committed test key is
refused unless allow_test_key), state_dir (the persisted command counters), bot_id, bind_host,
bind_port, bot_host, bot_port, download_dir, ack_timeout_s, command_retry_s, repair_period_s,
inactivity_timeout_s (CFDP, our own), poll_period_s, link_timeout_s (diagnostics: silent link),
clock_window_s (the bot-clock map's window), shutdown_disarm_timeout_s, orphan_disarm_retry_s.

Safing (speer_launcher/link/safing.py): the bot reports its state at its telemetry rate, so the first
live report after start is the answer to "what is the bot doing"; a bot armed in the tube while this
node has sent no arm (no mission holds it: the launcher restarted under it) is disarmed and the
operator told (WARN on /diagnostics, the log). On shutdown a bot armed in the tube is disarmed
first (bounded by shutdown_disarm_timeout_s); a bot in flight never is.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path
from typing import Any

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import Image, Imu
from speer_msgs.msg import BotFlightState, BotTelemetry
from speer_msgs.srv import ArmBot, SendTrim, UploadPlan
from std_srvs.srv import Trigger

from speer_common.diagnostics import DiagnosticsPublisher
from speer_common.errors import StartupError
from speer_common.health import Level
from speer_common.link.auth import bot_key, load_key, refuse_test_key
from speer_common.link.clock_map import ClockMap
from speer_common.link.commands import PLAN_FIELDS, Ack, Arm, Command, Disarm, PlanUpload, TrimCommand
from speer_common.link.errors import KeyFileError, LinkError
from speer_common.link.files import CfdpConfig, ReceivedFile
from speer_common.link.packets import APID_IMU, APID_RATE, APID_STATE, ImuSample, RateSample, StateReport
from speer_common.node_main import run_node
from speer_common.params import ParamSpec, declare
from speer_common.ros_time import to_stamp
from speer_launcher.link.ground import CommandResult, GroundLink, GroundLinkConfig, Received
from speer_launcher.link.safing import BotReport, orphan_arm, shutdown_disarm

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")

SPECS = (
    ParamSpec("key_file", "keys/sim_test_link.key", "HMAC key file (hex); relative = config dir", read_only=True),
    ParamSpec("bot_id", 1, "the bot in the tube: its link key is derived from key_file and this id; a change takes "
              "effect at ~/new_bot", min_value=1, max_value=2**32 - 1),
    ParamSpec("allow_test_key", False, "accept the committed TEST key although real backends run (bench only)",
              read_only=True),
    ParamSpec("real_backends", "", "the launcher's real backends, comma-separated (bringup sets it)", read_only=True),
    ParamSpec("state_dir", "/var/lib/speer/launcher", "persistent state: the link's command counters per bot",
              read_only=True),
    ParamSpec("bind_host", "0.0.0.0", "local UDP address", read_only=True),
    ParamSpec("bind_port", 0, "local UDP port; 0 = any free one (the bot follows the signed hello); flight: 47000",
              min_value=0, max_value=65535, read_only=True),
    ParamSpec("bot_host", "127.0.0.1", "bot address until authentic packets show where it is", read_only=True),
    ParamSpec("bot_port", 47001, "bot UDP port", min_value=1, max_value=65535, read_only=True),
    ParamSpec("download_dir", "", "where delivered files go, in bot<bot_id>/ each; empty = <tmp>/speer_downlink",
              read_only=True),
    ParamSpec("ack_timeout_s", 2.0, "default wait for a command's ack, s", min_value=0.05, max_value=60.0),
    ParamSpec("command_retry_s", 0.25, "resend an unacknowledged command after, s", min_value=0.01, max_value=10.0,
              read_only=True),
    ParamSpec("repair_period_s", 0.5, "ask for missing packets every, s", min_value=0.05, max_value=30.0,
              read_only=True),
    ParamSpec("inactivity_timeout_s", 30.0, "CFDP: abandon a silent transaction after, s", min_value=1.0,
              max_value=3600.0, read_only=True),
    ParamSpec("poll_period_s", 0.02, "link poll period, s", min_value=0.001, max_value=1.0, read_only=True),
    ParamSpec("link_timeout_s", 3.0, "diagnostics WARN when nothing heard for, s", min_value=0.1, max_value=600.0),
    ParamSpec("shutdown_disarm_timeout_s", 3.0, "on shutdown, wait this long for the ack of the disarm of a bot "
              "armed in the tube, s", min_value=0.0, max_value=30.0, read_only=True),
    ParamSpec("orphan_disarm_retry_s", 2.0, "a bot still found armed with no mission: resend the disarm after, s",
              min_value=0.1, max_value=60.0, read_only=True),
    ParamSpec("clock_window_s", 10.0, "bot-clock map: minimum-delay window, s", min_value=0.5, max_value=600.0,
              read_only=True),
)


def _finite(x: float) -> float:
    return float(x) if math.isfinite(x) else math.nan


class GroundLinkNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("ground_link_node", **kwargs)
        self.params = declare(self, SPECS)
        p = self.params
        try:
            self.master_key = load_key(p["key_file"])
            self.key = bot_key(self.master_key, int(p["bot_id"]))
            real = [b for b in str(p["real_backends"]).split(",") if b.strip()]
            refuse_test_key(self.key, real, bool(p["allow_test_key"]))
        except KeyFileError as exc:
            raise StartupError(str(exc)) from exc
        download = Path(p["download_dir"] or Path(tempfile.gettempdir()) / "speer_downlink")
        cfg = GroundLinkConfig(
            download_dir=download, bind_host=p["bind_host"], bind_port=int(p["bind_port"]), bot_host=p["bot_host"],
            bot_port=int(p["bot_port"]), command_retry_s=p["command_retry_s"], repair_period_s=p["repair_period_s"],
            cfdp=CfdpConfig(inactivity_timeout_s=p["inactivity_timeout_s"]), state_dir=Path(p["state_dir"]),
        )
        try:
            self.link = GroundLink(self.key, cfg, clock=self._now_s)
        except OSError as exc:
            raise StartupError(f"link at UDP {cfg.bind_host}:{cfg.bind_port}, state {cfg.state_dir}: {exc}") from exc
        self.pub_telemetry = self.create_publisher(BotTelemetry, "/bot/telemetry", 100)
        self.pub_state = self.create_publisher(BotFlightState, "/bot/flight_state", 10)
        self.pub_imu = self.create_publisher(Imu, "/bot/imu", 100)
        self.pub_imu_raw = self.create_publisher(Imu, "/bot/imu_raw", 100)
        self.clock_map = ClockMap(window_s=float(p["clock_window_s"]))
        self.pub_image = self.create_publisher(Image, "/bot/image", 5)
        self._msg_telemetry = BotTelemetry()
        self._msg_telemetry.header.frame_id = "bot"
        self._msg_no_flight, self._msg_no_imu = BotFlightState(), Imu()  # the defaults, never written
        self._no_registration = self._msg_telemetry.registration_status
        self._msg_imu_rate = self._imu(RateSample(0.0, (0.0, 0.0, 0.0)), self._msg_no_imu.header.stamp)
        self._msg_imu_raw = self._imu(ImuSample(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), self._msg_no_imu.header.stamp)
        self._flight_cache: tuple[StateReport, BotFlightState] | None = None
        # The service callbacks are coroutines that await the ack the poll timer delivers: they must
        # not share the timer's mutually exclusive group, or the timer never runs while they wait.
        commands = ReentrantCallbackGroup()
        self.create_service(UploadPlan, "~/upload_plan", self.on_upload_plan, callback_group=commands)
        self.create_service(ArmBot, "~/arm", self.on_arm, callback_group=commands)
        self.create_service(SendTrim, "~/trim", self.on_trim, callback_group=commands)
        self.create_service(Trigger, "~/new_bot", self.on_new_bot)
        self.diagnostics = DiagnosticsPublisher(self, "link", f"udp:{cfg.bind_port}")
        self._report_key()
        self._waiters: dict[int, Future] = {}
        self.latest_state: StateReport | None = None
        self.images_published = 0
        self.files_received: list[ReceivedFile] = []
        self.arm_sent = False  # an arm went out from this ground link and no disarm since: a mission holds it
        self.orphan_disarms = 0
        self._orphan_pending_since: float | None = None
        self.timer = self.create_timer(p["poll_period_s"], self.on_poll)
        self.health_timer = self.create_timer(0.5, self.on_health)

    def _now_s(self) -> float:
        import time

        return time.monotonic()  # link timers are wall-clock: the radio does not run on sim time

    # ---- link -> ROS -------------------------------------------------------------------------

    def on_poll(self) -> None:
        try:
            ev = self.link.poll()
        except Exception as exc:  # noqa: BLE001 - a fault here must not take disarm and trim down
            self.diagnostics.health.error(type(exc).__name__, f"link poll failed: {exc}")
            return
        for r in ev.telemetry:
            self._publish(r)
        for res in ev.results:
            fut = self._waiters.pop(res.counter, None)
            if fut is not None and not fut.done():
                fut.set_result(res)
        for f in ev.files:
            self._file(f)

    def _publish(self, r: Received) -> None:
        # One message object per kind, refilled for every packet (publish serialises before it
        # returns): building a BotTelemetry, an Imu and a BotFlightState per packet, their
        # covariance arrays and nested defaults, was most of this node's CPU at the IMU rate.
        now = self.get_clock().now()
        stamp = now.to_msg()
        if r.live:  # a repaired packet's arrival says nothing about the link's latency
            self.clock_map.observe(float(r.payload.bot_time_s), now.nanoseconds * 1e-9)
        msg = self._msg_telemetry
        msg.header.stamp = stamp
        msg.apid, msg.sequence_count = r.apid, r.seq_count
        msg.packets_lost = self.link.missing(r.apid)
        msg.bot_time_s = float(r.payload.bot_time_s)
        if isinstance(r.payload, StateReport) and r.live:
            self.latest_state = r.payload
            self._check_orphan_arm(r.payload)
        state = r.payload if isinstance(r.payload, StateReport) else self.latest_state
        if state is not None:
            msg.flight = self._flight_of(state, stamp)
            msg.battery_voltage_v = _finite(state.battery_voltage_v)
            msg.rssi_dbm = _finite(state.rssi_dbm)
            msg.registration_status = state.registration_status
        else:
            msg.flight = self._msg_no_flight
            msg.battery_voltage_v = 0.0
            msg.rssi_dbm = math.nan
            msg.registration_status = self._no_registration
        if isinstance(r.payload, ImuSample | RateSample):
            msg.imu = self._imu_into(r.payload, self._measured_stamp(float(r.payload.bot_time_s), stamp))
        else:
            msg.imu = self._msg_no_imu
        self.pub_telemetry.publish(msg)
        if r.live and isinstance(r.payload, StateReport):
            self.pub_state.publish(msg.flight)
        if r.live and isinstance(r.payload, RateSample):
            self.pub_imu.publish(msg.imu)
        elif r.live and isinstance(r.payload, ImuSample):
            self.pub_imu_raw.publish(msg.imu)

    def _flight_of(self, s: StateReport, stamp: Any) -> BotFlightState:
        """The flight message of state report s, built once per report (most packets carry the
        latest state again) and stamped with this packet's receive time."""
        if self._flight_cache is None or self._flight_cache[0] is not s:
            self._flight_cache = (s, self._flight(s, stamp))
        m = self._flight_cache[1]
        m.header.stamp = stamp
        return m

    def _imu_into(self, s: ImuSample | RateSample, stamp: Any) -> Imu:
        """_imu's message, filled into this node's one message of that kind."""
        return self._fill_imu(self._msg_imu_raw if isinstance(s, ImuSample) else self._msg_imu_rate, s, stamp)

    def _report_key(self) -> None:
        h = self.diagnostics.health
        h.set_value("key", self.key.describe())
        h.set_value("key_fingerprint", self.key.fingerprint)
        h.set_value("test_key", str(self.key.is_test_key).lower())

    def on_new_bot(self, _req: Any, response: Any) -> Any:
        self.key = bot_key(self.master_key, int(self.params["bot_id"]))
        dropped = self.link.new_bot(self.key)
        self._report_key()
        self.clock_map.reset()
        self.latest_state = None
        response.success = True
        response.message = (
            f"new bot session (bot {self.key.bot_id}): counts, heartbeat guard and clock map reset; "
            f"{dropped} commands dropped"
        )
        self.get_logger().info(response.message)
        return response

    def _measured_stamp(self, bot_time_s: float, fallback: Any) -> Any:
        """The sample's measurement time on this node's clock (the receive stamp until the map has data)."""
        t = self.clock_map.to_local(bot_time_s)
        if not (math.isfinite(t) and t >= 0.0):
            return fallback
        return to_stamp(t)

    @staticmethod
    def _flight(s: StateReport, stamp: Any) -> BotFlightState:
        m = BotFlightState()
        m.header.stamp = stamp
        m.header.frame_id = "bot"
        m.state, m.plan_id = s.state, s.plan_id
        i = m.inhibits
        i.armed, i.launch_detected, i.free_fall_confirmed = s.armed, s.launch_detected, s.free_fall_confirmed
        i.free_fall_duration_s = _finite(s.free_fall_duration_s)
        i.launch_pulse_peak_mps2 = _finite(s.launch_pulse_peak_mps2)
        i.last_safing_reason = s.last_safing_reason
        m.time_since_launch_s = _finite(s.time_since_launch_s)
        m.measured_launch_speed_mps = _finite(s.measured_launch_speed_mps)
        m.ignition_time_s = _finite(s.ignition_time_s)
        m.spin_rate_radps = _finite(s.spin_rate_radps)
        m.transition_reason = s.transition_reason
        return m

    @classmethod
    def _imu(cls, s: ImuSample | RateSample, stamp: Any) -> Imu:
        m = Imu()
        m.header.frame_id = "bot"
        m.orientation_covariance[0] = -1.0
        if not isinstance(s, ImuSample):
            m.linear_acceleration_covariance[0] = -1.0  # a rate sample carries no acceleration
        return cls._fill_imu(m, s, stamp)

    @staticmethod
    def _fill_imu(m: Imu, s: ImuSample | RateSample, stamp: Any) -> Imu:
        """The sample's stamp, rates and (a raw sample's) acceleration into m; the rest as it was."""
        m.header.stamp = stamp
        w = m.angular_velocity
        w.x, w.y, w.z = (float(v) for v in s.gyro_radps)
        if isinstance(s, ImuSample):
            a = m.linear_acceleration
            a.x, a.y, a.z = (float(v) for v in s.accel_mps2)
        return m

    def _file(self, f: ReceivedFile) -> None:
        self.files_received.append(f)
        if not f.complete:
            self.diagnostics.health.error("FileIncomplete", f"file {f.name} arrived incomplete", level=Level.WARN)
            return
        if not f.name.lower().endswith(IMAGE_SUFFIXES):
            return
        import cv2
        import numpy as np

        img = cv2.imdecode(np.frombuffer(f.path.read_bytes(), np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            self.diagnostics.health.error("ImageDecodeError", f"{f.name} is not a decodable image", level=Level.WARN)
            return
        msg = Image()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = "bot_" + f.name.split("_", 1)[0]
        msg.height, msg.width = int(img.shape[0]), int(img.shape[1])
        msg.encoding, msg.is_bigendian, msg.step = "bgr8", 0, int(img.shape[1] * 3)
        msg.data = img.tobytes()
        self.pub_image.publish(msg)
        self.images_published += 1

    # ---- a bot armed with no mission ----------------------------------------------------------

    @staticmethod
    def _report(s: StateReport | None) -> BotReport | None:
        return None if s is None else BotReport(int(s.state), bool(s.armed), int(s.plan_id))

    def _check_orphan_arm(self, s: StateReport) -> None:
        """Every live state report: a bot armed in the tube that no arm of ours holds is disarmed
        (once per `orphan_disarm_retry_s` while it stays armed), and the operator is told."""
        why = orphan_arm(self._report(s), self.arm_sent)
        if why is None:
            self._orphan_pending_since = None
            return
        now = self._now_s()
        if self._orphan_pending_since is not None and now - self._orphan_pending_since < float(
                self.params["orphan_disarm_retry_s"]):
            return
        self._orphan_pending_since = now
        self.orphan_disarms += 1
        self.diagnostics.health.error("OrphanArm", why, level=Level.WARN)
        self.get_logger().warning(why)
        plan_id = int(s.plan_id)
        try:
            counter = self.link.submit(lambda n: Disarm(n, plan_id), float(self.params["ack_timeout_s"]))
        except (OSError, LinkError) as exc:
            self.diagnostics.health.error(type(exc).__name__, f"disarm of a bot found armed not sent: {exc}")
            return
        fut: Future = Future()
        fut.add_done_callback(self._on_orphan_disarm)
        self._waiters[counter] = fut

    def _on_orphan_disarm(self, fut: Future) -> None:
        res: CommandResult = fut.result()
        if res.ack is not None and res.ack.accepted and not res.ack.armed:
            text = f"bot found armed with no mission: disarmed ({res.ack.message})"
            self.get_logger().warning(text)
            self.diagnostics.health.set_value("orphan_arm", text)
        else:
            text = ("bot found armed with no mission: disarm FAILED ("
                    f"{res.ack.message if res.ack is not None else self._timeout_text(res)}); retrying")
            self.get_logger().error(text)
            self.diagnostics.health.error("OrphanDisarmFailed", text)

    def disarm_on_shutdown(self) -> str:
        """A bot armed in the tube is disarmed before this end of the link goes away (bounded wait for
        the ack, polling the link here: the executor may already be stopped). Returns what happened."""
        import time

        why = shutdown_disarm(self._report(self.latest_state))
        if why is None:
            return "no bot armed in the tube: nothing to disarm"
        self.get_logger().warning(why)
        s = self.latest_state
        assert s is not None
        plan_id = int(s.plan_id)
        limit = float(self.params["shutdown_disarm_timeout_s"])
        try:
            counter = self.link.submit(lambda n: Disarm(n, plan_id), max(limit, 0.05))
        except (OSError, LinkError) as exc:
            return f"shutdown disarm FAILED: not sent: {exc}"
        deadline = time.monotonic() + limit
        while time.monotonic() < deadline:
            for res in self.link.poll().results:
                if res.counter == counter:
                    if res.ack is not None and res.ack.accepted:
                        return f"shutdown: bot disarmed ({res.ack.message})"
                    return f"shutdown disarm FAILED: {res.ack.message if res.ack else self._timeout_text(res)}"
            time.sleep(0.01)
        return f"shutdown disarm FAILED: no ack within {limit:g} s"

    # ---- ROS -> link -------------------------------------------------------------------------

    async def _command(self, make: Any, timeout_s: float) -> CommandResult:
        timeout = timeout_s if timeout_s > 0 else float(self.params["ack_timeout_s"])
        try:
            counter = self.link.submit(make, timeout)
        except (OSError, LinkError) as exc:  # the counter could not be persisted: nothing was sent
            self.diagnostics.health.error(type(exc).__name__, f"command not sent: {exc}")
            cmd = make(0)
            return CommandResult(0, cmd, Ack(0, cmd.kind, False, f"not sent: {exc}"), 0.0)
        fut: Future = Future()
        self._waiters[counter] = fut
        result: CommandResult = await fut
        return result

    @staticmethod
    def _timeout_text(res: CommandResult) -> str:
        return (f"timeout after {res.round_trip_s:.2f} s: no ack from the bot (it may or may not have executed "
                f"command {res.command.kind.name.lower()} #{res.counter})")

    async def on_upload_plan(self, request: UploadPlan.Request, response: UploadPlan.Response) -> UploadPlan.Response:
        plan: dict[str, float | int] = {f: getattr(request.plan, f) for f in PLAN_FIELDS}
        response.expected_checksum = _plan_checksum(plan)
        res = await self._command(lambda n: PlanUpload(n, plan), request.timeout_s)
        if res.ack is None:
            response.accepted, response.message = False, self._timeout_text(res)
            return response
        response.accepted, response.message, response.plan_checksum = res.ack.accepted, res.ack.message, \
            res.ack.plan_checksum
        if res.ack.accepted and response.expected_checksum and res.ack.plan_checksum != response.expected_checksum:
            response.accepted = False
            response.message = (f"bot accepted but its checksum {res.ack.plan_checksum} differs from the plan sent "
                                f"{response.expected_checksum}")
        return response

    async def on_arm(self, request: ArmBot.Request, response: ArmBot.Response) -> ArmBot.Response:
        plan_id = int(request.plan_id)

        def make(n: int) -> Command:
            return Arm(n, plan_id) if request.arm else Disarm(n, plan_id)

        if request.arm:
            self.arm_sent = True  # from here a mission holds the arm (until its disarm goes out)
        res = await self._command(make, request.timeout_s)
        if not request.arm and res.ack is not None and res.ack.accepted:
            self.arm_sent = False
        s = self.latest_state
        if s is not None:
            response.inhibits.launch_detected = s.launch_detected
            response.inhibits.free_fall_confirmed = s.free_fall_confirmed
            response.inhibits.free_fall_duration_s = _finite(s.free_fall_duration_s)
            response.inhibits.launch_pulse_peak_mps2 = _finite(s.launch_pulse_peak_mps2)
            response.inhibits.last_safing_reason = s.last_safing_reason
        if res.ack is None:
            response.accepted, response.message = False, self._timeout_text(res)
            response.inhibits.armed = bool(s.armed) if s is not None else False
            return response
        response.accepted, response.message = res.ack.accepted, res.ack.message
        response.plan_checksum = res.ack.plan_checksum
        response.inhibits.armed = res.ack.armed
        response.inhibits.launch_detected = res.ack.launch_detected
        response.inhibits.free_fall_confirmed = res.ack.free_fall_confirmed
        return response

    async def on_trim(self, request: SendTrim.Request, response: SendTrim.Response) -> SendTrim.Response:
        t = request.trim

        def make(n: int) -> Command:
            return TrimCommand(n, int(t.plan_id), int(t.counter), float(t.ignition_time_s), float(t.trim_s),
                               float(t.sigma_s), int(t.stamp.sec), int(t.stamp.nanosec))

        res = await self._command(make, request.timeout_s)
        if res.ack is None:
            response.accepted, response.message = False, self._timeout_text(res)
        else:
            response.accepted, response.message = res.ack.accepted, res.ack.message
        return response

    # ---- health ------------------------------------------------------------------------------

    def on_health(self) -> None:
        h = self.diagnostics.health
        now = self._now_s()
        heard = self.link.last_heard_s
        for k, v in sorted(self.link.stats.items()):
            h.set_value(f"link/{k}", v)
        for name, apid in (("state", APID_STATE), ("imu", APID_IMU), ("rate", APID_RATE)):
            h.set_value(f"missing/{name}", self.link.missing(apid))
        st = self.link.last_status
        if st is not None:
            for k, v in sorted(st.commands_rejected.items()):
                h.set_value(f"bot_rejected/{k}", v)
            h.set_value("bot_files_pending", st.files_pending)
        h.set_value("bot_address", f"{self.link.bot_address[0]}:{self.link.bot_address[1]}")
        h.set_value("bot_boot", self.link.bot_boot)
        h.set_value("command_counter", self.link.counters.last)
        h.set_value("images_published", self.images_published)
        h.set_value("real_backends", self.params["real_backends"])
        mapped = self.clock_map.valid
        h.set_value("clock_mapped", str(bool(mapped)).lower())
        h.set_value("clock_offset_s", f"{self.clock_map.offset_s:.6f}" if mapped else "nan")
        refused = sum(self.link.stats[k] for k in ("crc", "malformed", "forged", "replayed", "unknown_apid", "old_boot",
                                                   "error"))
        if st is not None and not st.provisioned:
            h.level, h.message = Level.ERROR, "the bot is unprovisioned (its counters were lost): it refuses commands"
        elif heard is None:
            h.stale("nothing heard from the bot yet")
        elif now - heard > float(self.params["link_timeout_s"]):
            h.level, h.message = Level.WARN, f"link silent for {now - heard:.1f} s"
        elif refused:
            h.level, h.message = Level.WARN, f"link up; {refused} packets refused (see counters)"
        else:
            h.ok(f"link up, last packet {now - heard:.2f} s ago")

    def destroy_node(self) -> None:
        try:
            outcome = self.disarm_on_shutdown()
            self.get_logger().info(outcome)
        finally:
            self.link.close()
        super().destroy_node()


def _plan_checksum(plan: dict[str, float | int]) -> str:
    """The launcher's checksum of the plan it sends, by the shared plan contract when present."""
    try:
        from speer_common.ignition_plan import IgnitionPlan  # type: ignore[import-untyped,import-not-found,unused-ignore]
    except ImportError:
        return ""
    return str(IgnitionPlan(**plan).checksum())  # type: ignore[arg-type,unused-ignore]


def main(args: list[str] | None = None) -> int:
    return run_node(GroundLinkNode, args)
