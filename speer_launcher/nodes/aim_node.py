"""`aim_node` (node `aim`, namespace /launcher): launch elevation, sensor-head tilt and the
release latch, all positional servos on the Maestro.

ROS interface (names relative to the namespace; the sequencer uses the full names):
- service `/launcher/aim/set_elevation` (speer_msgs/srv/SetElevation): `elevation_rad` = launch
  elevation above the horizon. Refused with the reason if not finite, outside the launcher's min/max launch
  angle (launcher.yaml) or outside the servo's calibration table. Returns at once with the pulse
  commanded, the elevation commanded and `expected_settle_s` (the move at the servo's speed limit
  plus `settle_margin_s`); `aim_state.at_target` turns true when the servo has settled there.
  Refused while the latch is open (no re-aiming a launcher that has released).
- service `/launcher/aim/set_tilt` (speer_msgs/srv/SetTilt), only when `tilt_enabled`: `tilt_rad`,
  the sensor-head boresight below the horizon, same rules against its own table.
- service `/launcher/aim/release` (speer_msgs/srv/Release): opens the latch only if every check
  of speer_launcher/aim/core.py passes against the committed plan on `solution_topic` (the
  trajectory solver's latched `solution`, i.e. /launcher/solution), the latest `preload_state`
  and `wheel_state` and this node's own elevation; otherwise refused with every failed check and
  its numbers in `message` ("refused: ...; ..."), the latch left closed. On success the release
  instant (node clock, taken right after the latch command is written) is published on `release`
  (std_msgs/Header, frame `launcher`, latched) and returned as `release_stamp`
  (builtin_interfaces/Time); the backend is told the instant (`released`: a simulated latch opens then).
- service `/launcher/aim/close_latch` (std_srvs/Trigger): latch closed (the next bot).
- topics `aim_state` (speer_msgs/AimState, `state_rate_hz`), `release`, `/diagnostics`.

Angles -> pulses through per-servo calibration tables in config/aim.yaml (interpolated; the
table is what was measured, so angles outside it are refused). Nothing moves at start: no servo
gets a pulse before its service is called; the latch is taken as closed (it is spring-loaded).
Backends: `maestro_serial` (`port`, `baud`, `device`, channels) and whatever another package
registers (speer_sim: `sim`, on the simulated world). A lost device refuses every service with
the reason (the latch command cannot have been sent) and is retried every `reconnect_period_s`.
"""

from __future__ import annotations

import math
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from speer_msgs.msg import AimState, LaunchSolution, PreloadState, WheelState
from speer_msgs.srv import Release, SetElevation, SetTilt
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from speer_common.config_files import load_launcher
from speer_common.diagnostics import DiagnosticsPublisher
from speer_common.errors import BackendError, StartupError
from speer_common.node_main import run_node
from speer_common.params import ParamSpec, backend_spec, declare
from speer_common.paths import config_dir
from speer_common.plan import InputError
from speer_common.ros_time import now_s
from speer_launcher.aim.backends import REGISTRY, AimServos
from speer_launcher.aim.core import (
    ElevationView,
    PlanView,
    PreloadView,
    ReleaseTolerances,
    ServoCalibration,
    WheelView,
    maestro_speed_units,
    release_failures,
)

LAUNCHER_FRAME = "launcher"

PARAMS = (
    backend_spec(REGISTRY.names()),
    ParamSpec("port", "", "maestro_serial: serial device of the Maestro", read_only=True),
    ParamSpec("baud", 115200, "maestro_serial: baud rate", min_value=1200, max_value=200000, read_only=True),
    ParamSpec("device", 12, "maestro_serial: Pololu device number", min_value=0, max_value=127, read_only=True),
    ParamSpec("serial_timeout_s", 0.1, "maestro_serial: reply timeout, s", min_value=0.005, max_value=2.0,
              read_only=True),
    ParamSpec("elevation_channel", 2, "Maestro channel of the elevation servo", min_value=0, max_value=23,
              read_only=True),
    ParamSpec("latch_channel", 3, "Maestro channel of the latch servo", min_value=0, max_value=23, read_only=True),
    ParamSpec("tilt_enabled", False, "the sensor head has a tilt servo (config sensor_head)", read_only=True),
    ParamSpec("tilt_channel", 4, "Maestro channel of the sensor-head tilt servo", min_value=0, max_value=23,
              read_only=True),
    ParamSpec("elevation_cal_angle_rad", [0.17453, 0.7854, 1.39626], "elevation table: angles, rad", read_only=True),
    ParamSpec("elevation_cal_pulse_s", [1.05e-3, 1.5e-3, 1.95e-3], "elevation table: pulses, s", read_only=True),
    ParamSpec("tilt_cal_angle_rad", [0.0, 0.7854, 1.5708], "tilt table: angles below the horizon, rad",
              read_only=True),
    ParamSpec("tilt_cal_pulse_s", [1.0e-3, 1.5e-3, 2.0e-3], "tilt table: pulses, s", read_only=True),
    ParamSpec("latch_closed_pulse_s", 1.1e-3, "latch servo pulse holding the bot, s", min_value=5e-4,
              max_value=2.5e-3, read_only=True),
    ParamSpec("latch_open_pulse_s", 1.9e-3, "latch servo pulse releasing the bot, s", min_value=5e-4,
              max_value=2.5e-3, read_only=True),
    ParamSpec("elevation_speed_radps", 0.5, "elevation servo speed limit, rad/s", min_value=0.01, max_value=10.0,
              read_only=True),
    ParamSpec("tilt_speed_radps", 1.0, "tilt servo speed limit, rad/s", min_value=0.01, max_value=10.0,
              read_only=True),
    ParamSpec("latch_speed_s_per_s", 4e-3, "latch servo pulse slew (sim; the Maestro runs it unlimited), s/s",
              min_value=1e-4, max_value=1.0, read_only=True),
    ParamSpec("settle_margin_s", 0.3, "added to the move time before at_target (mechanical lag), s",
              min_value=0.0, max_value=5.0),
    ParamSpec("preload_tolerance_m", 0.0005, "release: compression vs plan, m", min_value=1e-5, max_value=0.01),
    ParamSpec("wheel_tolerance_rel", 0.10, "release: wheel speed vs plan, share of the plan's", min_value=0.001,
              max_value=0.5),
    ParamSpec("elevation_tolerance_rad", math.radians(0.2), "release: elevation vs plan, rad", min_value=1e-5,
              max_value=0.1),
    ParamSpec("max_state_age_s", 1.0, "release: preload/wheel state older than this is stale, s",
              min_value=0.05, max_value=30.0),
    ParamSpec("solution_topic", "solution", "committed LaunchSolution (latched)", read_only=True),
    ParamSpec("preload_state_topic", "preload_state", "PreloadState of the preload node", read_only=True),
    ParamSpec("wheel_state_topic", "wheel_state", "WheelState of the spin node", read_only=True),
    ParamSpec("launcher_config", "", "launcher YAML (launch angle limits); empty = config/launcher.yaml",
              read_only=True),
    ParamSpec("state_rate_hz", 10.0, "aim_state rate, Hz", min_value=0.5, max_value=100.0, read_only=True),
    ParamSpec("reconnect_period_s", 1.0, "retry a lost Maestro this often, s", min_value=0.1, max_value=60.0,
              read_only=True),
)


class AimNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("aim", **kwargs)
        self.params = declare(self, PARAMS)
        p = self.params
        try:
            lp = load_launcher(p["launcher_config"] or config_dir() / "launcher.yaml")
            self.cal = {
                "elevation": ServoCalibration.build("elevation", p["elevation_cal_angle_rad"],
                                                    p["elevation_cal_pulse_s"]),
            }
            if p["tilt_enabled"]:
                self.cal["tilt"] = ServoCalibration.build("tilt", p["tilt_cal_angle_rad"], p["tilt_cal_pulse_s"])
        except (InputError, ValueError) as exc:
            raise StartupError(str(exc)) from None
        self.angle_limits = (lp.min_launch_angle_rad, lp.max_launch_angle_rad)
        latch_span = abs(p["latch_open_pulse_s"] - p["latch_closed_pulse_s"])
        speeds = {name: p[f"{name}_speed_radps"] * c.max_slope_s_per_rad() for name, c in self.cal.items()}
        speeds["latch"] = float(p["latch_speed_s_per_s"])
        self.latch_move_s = latch_span / speeds["latch"]
        channels = {"elevation": p["elevation_channel"], "latch": p["latch_channel"]}
        maestro_speeds = {name: maestro_speed_units(c, p[f"{name}_speed_radps"]) for name, c in self.cal.items()}
        maestro_speeds["latch"] = 0  # the latch opens as fast as it can
        if p["tilt_enabled"]:
            channels["tilt"] = p["tilt_channel"]
        self.servos: AimServos = REGISTRY.create(
            p["backend"], node=self, speeds_s_per_s=speeds, port=p["port"], baud=p["baud"],
            device=p["device"], timeout_s=p["serial_timeout_s"], channels=channels, maestro_speeds=maestro_speeds,
        )
        self.diagnostics = DiagnosticsPublisher(self, "aim servos", f"maestro:{p['port'] or p['backend']}")
        self.fault = ""
        self._configure()
        self.target: dict[str, float | None] = {"elevation": None, "tilt": None}
        self.settle_at: dict[str, float] = {"elevation": math.inf, "tilt": math.inf}
        self.pulse_cmd: dict[str, float] = {"elevation": 0.0, "tilt": 0.0, "latch": 0.0}
        self.latch_closed = True
        self.releases = 0
        self.plan: LaunchSolution | None = None
        self.preload: tuple[PreloadState, float] | None = None
        self.wheels: tuple[WheelState, float] | None = None
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(LaunchSolution, p["solution_topic"], self.on_solution, latched)
        self.create_subscription(PreloadState, p["preload_state_topic"], self.on_preload, 10)
        self.create_subscription(WheelState, p["wheel_state_topic"], self.on_wheels, 10)
        self.state_pub = self.create_publisher(AimState, "aim_state", 10)
        self.release_pub = self.create_publisher(Header, "release", latched)
        self.create_service(SetElevation, "~/set_elevation", self.on_set_elevation)
        if p["tilt_enabled"]:
            self.create_service(SetTilt, "~/set_tilt", self.on_set_tilt)
        self.create_service(Release, "~/release", self.on_release)
        self.create_service(Trigger, "~/close_latch", self.on_close_latch)
        self.create_timer(1.0 / float(p["state_rate_hz"]), self.on_state)
        self.create_timer(float(p["reconnect_period_s"]), self.on_reconnect)

    def now_s(self) -> float:
        return now_s(self.get_clock())

    def _configure(self) -> None:
        try:
            self.servos.configure()
            self.servos.activate()
        except BackendError as exc:
            if not exc.retriable:
                raise StartupError(str(exc)) from None
            self._set_fault(exc)
            return
        if self.fault:
            self.get_logger().info(f"aim servos back after: {self.fault}")
        self.fault = ""

    def _set_fault(self, exc: BackendError) -> None:
        self.fault = f"{type(exc).__name__}: {exc}"
        self.diagnostics.health.error(type(exc).__name__, str(exc))
        self.get_logger().error(f"aim servos in fault: {self.fault}", throttle_duration_sec=2.0)

    # --- inputs ----------------------------------------------------------------------------
    def on_solution(self, msg: LaunchSolution) -> None:
        self.plan = msg

    def on_preload(self, msg: PreloadState) -> None:
        self.preload = (msg, self.now_s())

    def on_wheels(self, msg: WheelState) -> None:
        self.wheels = (msg, self.now_s())

    # --- services --------------------------------------------------------------------------
    def _set_angle(self, servo: str, angle: float, resp: Any) -> Any:
        """Shared by set_elevation and set_tilt; the response's angle field is `<servo>_rad`."""
        cal = self.cal[servo]
        reason = cal.check(angle)
        if reason is None and servo == "elevation":
            lo, hi = self.angle_limits
            if not lo <= angle <= hi:
                reason = (
                    f"elevation {angle:.4f} rad ({math.degrees(angle):.2f} deg) outside the launcher's "
                    f"{lo:.4f}-{hi:.4f} rad ({math.degrees(lo):.1f}-{math.degrees(hi):.1f} deg)"
                )
        if reason is None and self.fault:
            reason = f"Maestro unavailable: {self.fault}"
        if reason is None and not self.latch_closed and servo == "elevation":
            reason = "latch open: the launcher is not re-aimed before the latch is closed"
        if reason is not None:
            self.diagnostics.health.count(f"refused_{servo}")
            resp.success, resp.message = False, f"refused: {reason}"
            return resp
        pulse = cal.pulse(angle)
        now = self.now_s()
        try:
            start = self.servos.position(servo, now) if self.pulse_cmd[servo] else 0.0
            self.servos.set_pulse(servo, pulse, now, angle)
        except BackendError as exc:
            self._set_fault(exc)
            resp.success, resp.message = False, f"refused: Maestro lost: {exc}"
            return resp
        speed = self.params[f"{servo}_speed_radps"] * cal.max_slope_s_per_rad()
        move = abs(pulse - start) / speed if start else 0.0
        settle = move + float(self.params["settle_margin_s"])
        self.target[servo], self.pulse_cmd[servo], self.settle_at[servo] = angle, pulse, now + settle
        resp.success = True
        resp.message = f"{servo} to {math.degrees(angle):.3f} deg ({pulse * 1e6:.1f} us)"
        resp.pulse_s, resp.expected_settle_s = pulse, settle
        setattr(resp, f"{servo}_rad", angle)
        return resp

    def on_set_elevation(self, req: SetElevation.Request, resp: SetElevation.Response) -> SetElevation.Response:
        return self._set_angle("elevation", float(req.elevation_rad), resp)

    def on_set_tilt(self, req: SetTilt.Request, resp: SetTilt.Response) -> SetTilt.Response:
        return self._set_angle("tilt", float(req.tilt_rad), resp)

    def settled(self, servo: str, now_s: float) -> bool:
        if self.target[servo] is None or now_s < self.settle_at[servo]:
            return False
        try:
            return abs(self.servos.position(servo, now_s) - self.pulse_cmd[servo]) <= 0.5e-6
        except BackendError as exc:
            self._set_fault(exc)
            return False

    def release_checks(self, now_s: float) -> list[str]:
        p = self.params
        plan = None
        if self.plan is not None:
            s = self.plan
            plan = PlanView(bool(s.feasible), int(s.site_id), float(s.launch_angle_rad),
                            float(s.spring_compression_m),
                            (float(s.wheel_speeds_radps[0]), float(s.wheel_speeds_radps[1])))
        preload = None
        if self.preload is not None:
            m, t = self.preload
            preload = PreloadView(int(m.state), float(m.compression_m), bool(m.position_uncertain),
                                  int(m.error_status), now_s - t)
        wheels = None
        if self.wheels is not None:
            w, t = self.wheels
            wheels = WheelView(str(w.phase), bool(w.at_target), bool(w.feedback_valid), bool(w.fault),
                               (float(w.speed_radps[0]), float(w.speed_radps[1])), now_s - t)
        elev = ElevationView(self.target["elevation"], self.settled("elevation", now_s))
        tol = ReleaseTolerances(float(p["preload_tolerance_m"]), float(p["wheel_tolerance_rel"]),
                                float(p["elevation_tolerance_rad"]), float(p["max_state_age_s"]))
        bad = release_failures(plan, preload, wheels, elev, self.latch_closed, tol)
        if self.fault:
            bad.insert(0, f"Maestro unavailable: {self.fault}")
        return bad

    def on_release(self, _req: Release.Request, resp: Release.Response) -> Release.Response:
        now = self.now_s()
        bad = self.release_checks(now)
        if bad:
            self.diagnostics.health.count("refused_releases")
            self.get_logger().warning(f"release refused: {'; '.join(bad)}")
            resp.released, resp.message = False, "refused: " + "; ".join(bad)
            return resp
        try:
            self.servos.set_pulse("latch", float(self.params["latch_open_pulse_s"]), now)
        except BackendError as exc:
            self._set_fault(exc)
            resp.released, resp.message = False, f"refused: Maestro lost before the latch opened: {exc}"
            return resp
        stamp = self.get_clock().now()
        self.latch_closed = False
        self.pulse_cmd["latch"] = float(self.params["latch_open_pulse_s"])
        self.servos.released(stamp.nanoseconds)
        header = Header(stamp=stamp.to_msg(), frame_id=LAUNCHER_FRAME)
        self.release_pub.publish(header)
        self.releases += 1
        self.diagnostics.health.count("releases")
        self.get_logger().info(f"released at {stamp.nanoseconds * 1e-9:.6f} s")
        resp.released, resp.message, resp.release_stamp = True, "released", header.stamp
        return resp

    def on_close_latch(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        try:
            self.servos.set_pulse("latch", float(self.params["latch_closed_pulse_s"]), self.now_s())
        except BackendError as exc:
            self._set_fault(exc)
            resp.success, resp.message = False, f"Maestro lost: {exc}"
            return resp
        self.latch_closed = True
        self.pulse_cmd["latch"] = float(self.params["latch_closed_pulse_s"])
        resp.success, resp.message = True, "latch closed"
        return resp

    # --- timers ----------------------------------------------------------------------------
    def on_state(self) -> None:
        now = self.now_s()
        m = AimState()
        m.header.stamp = self.get_clock().now().to_msg()
        m.header.frame_id = LAUNCHER_FRAME
        tgt = self.target["elevation"]
        m.target_elevation_rad = tgt if tgt is not None else math.nan
        m.elevation_rad = math.nan
        if tgt is not None and not self.fault:
            try:
                m.elevation_rad = self.cal["elevation"].angle(self.servos.position("elevation", now))
                self.servos.check(now)
            except BackendError as exc:
                self._set_fault(exc)
        m.at_target = self.settled("elevation", now) if not self.fault else False
        m.latch_closed = self.latch_closed
        m.latch_servo_pulse_s = self.pulse_cmd["latch"]
        m.elevation_servo_pulse_s = self.pulse_cmd["elevation"]  # what `calibrate servo` pairs with the angle got
        self.state_pub.publish(m)
        if not self.fault:
            self.diagnostics.health.ok(f"releases {self.releases}; latch {'closed' if self.latch_closed else 'open'}")

    def on_reconnect(self) -> None:
        if self.fault:
            self._configure()


def main() -> int:
    return run_node(AimNode)
