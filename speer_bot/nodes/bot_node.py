"""`bot_node`: the bot's flight node (runs on the bot's Pi Zero), namespace /bot.

It feeds its IMU's samples, as they arrive, to the flight core (speer_bot/flight/core.py: the state
machine with the three ignition inhibits) and switches the igniter when, and only when, the core
orders it. Everything it says to or hears from the launcher goes through the link library
(speer_bot/link: BotLink, UDP over LTE, HMAC-verified commands, CCSDS telemetry stored first, CFDP
files); it publishes none of the /bot/* topics ground_link_node republishes on the launcher side.

Interface
- Link, in (verified by BotLink, each answered once with link.ack(...)):
  plan upload (speer_msgs/IgnitionPlan fields; the ack carries the plan checksum the core computed,
  speer_common/ignition_plan.py), arm (plan_id), disarm, ignition trim (IgnitionTrim: new
  ignition_time_s from separation, trim_s). Refusals carry the core's reason.
- Link, out: StateReport (flight state, the three inhibits, free-fall time, pulse peak, time since
  the detected exit, measured launch delta-v, ignition time in force, |gyro|, modem RSSI/registration,
  last safing reason, the reason of the latest transition) at telemetry_hz and at every transition;
  ImuSample (raw accel + gyro, body frame) at imu_telemetry_hz; RateSample (bias-corrected gyro,
  body frame, rad/s) at gyro_stream_hz while the bot is in the launcher (SAFE, PLAN_LOADED, ARMED)
  and its gyro is calibrated: the spin loop closes on it (ground_link_node republishes /bot/imu);
  camera JPEGs (cam0_NNNNNN.jpg) at camera_hz from ARMED on, each with its sidecar cam0_NNNNNN.json
  (speer_common/frame_sidecar.py: the IMU time, time since separation, flight state and the attitude
  estimate with its sigma when the capture started); the flight log (flight_log_bot<id>.json:
  every transition and inhibit event with time and reason, and the burn as the IMU saw it: thrust
  onset after the fire command, i.e. the igniter's real delay, and the delivered delta-v) once the
  flight ends (SAFED, SCIENCE), with the IMU samples the core flew on (imu_bot<id>.csv: 1 s before
  the launch pulse to the flight's end, full rate, flight/imu_record.py) for the ground's replay.
- Attitude (speer_bot/flight/attitude.py): reset to the plan's loading attitude at each gyro
  calibration the core completes (the bot at rest in the loader), then integrated over every block
  of bias-corrected rates; none without a plan that carries one.
- /diagnostics (diagnostic_msgs, 1 Hz and at once on a change of level): `bot_node: bot` (backend
  and core counters), `bot_node: imu` and `bot_node: modem`, each device's condition re-judged every
  health_poll_s in every flight state, idle included, and cleared when it goes: the IMU's WHO_AM_I
  (read every second), no answer, no samples, FIFO overruns (drivers/lsm6dsox/health.py); the
  modem not answering, its port failed, not registered (drivers/ec25/health.py). The modem's query
  runs on a worker thread: a silent modem waits out its timeouts there, never in the IMU's path.
  A backend another package registers
  (speer_sim's `sim` IMU, igniter and camera) creates its own interfaces to its world on this node.
  The igniter is fired at the IMU sample time at which the core decided plus the backend's read
  latency after that sample became readable (zero for the real chip).
- Parameters (read-only unless noted): imu_backend lsm6dsox_i2c, igniter_backend gpio,
  camera_backend v4l2|none, modem_backend ec25_serial (each also any registered backend:
  speer_sim's sim, which declares its own `scenario` and `seed`), odr_hz (LSM6DSOX code, Hz),
  poll_hz (Hz, core steps: rw), coast_poll_hz (Hz: from the launch pulse to ignition, so the
  ignition waits at most one read; 1 kHz), telemetry_hz, imu_telemetry_hz, gyro_stream_hz, camera_hz (Hz, rw),
  flight_camera_hz (Hz, from the launch to the landing; 0: camera_hz), camera_look nadir|forward|none,
  camera_look_depression_deg and camera_look_azimuth_deg (in flight each
  frame waits, within a frame period, for the spin phase nearest the look), modem_poll_s (s, rw), health_poll_s (s),
  link_key_file, bot_id, allow_test_key (the committed test key is refused with any real backend unless true),
  link_bind_port, link_ground_host, link_ground_port,
  store_dir (persistent: packets, files, link counters; provisioned with `speer provision-bot`),
  arm_timeout_s, link_loss_disarm_s (the bot disarms itself, in the tube only), i2c_bus,
  i2c_address, imu_read_mode fifo|drdy, imu_chip lsm6dsox|ism330dhcx, gpio_chip,
  igniter_line, fire_pulse_s (s), pulse_service_s (s: the pulse ends on a steady-clock timer, never on
  IMU time alone; a failed fire is retried inside the pulse window), camera_device, camera_width and
  camera_height (px, 160 x 120; a scout mapping the floor wants 320 x 240), modem_port.
Time: the core runs on the IMU's own sample timestamps (sim time in sim, the host's monotonic clock
via the driver's ODR grid on the Pi); timers only poll.
"""

from __future__ import annotations

import json
import math
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from rclpy.node import Node

from speer_bot.drivers.camera import CAMERA_BACKENDS, CameraBackend
from speer_bot.drivers.ec25.backends import ModemTimeoutError
from speer_bot.drivers.ec25.health import ModemHealth
from speer_bot.drivers.fire_pulse import FirePulse
from speer_bot.drivers.igniter import IGNITER_BACKENDS, IgniterBackend
from speer_bot.drivers.imu import IMU_BACKENDS, ImuBackend
from speer_bot.flight.attitude import AttitudeError, AttitudeEstimator, ErrorModel
from speer_bot.flight.capture_phase import LOOK_NAMES, delay_to_look, look_direction
from speer_bot.flight.core import CoreConfig, FlightCore
from speer_bot.flight.flight_loop import FlightLoop, LoopBlock
from speer_bot.flight.imu_record import FlightImuRecord
from speer_bot.flight.self_protection import ProtectionConfig, SelfProtection
from speer_bot.flight.states import State, Transition
from speer_common.diagnostics import DiagnosticsPublisher
from speer_common.errors import BackendError, StartupError
from speer_common.frame_sidecar import BORESIGHT_BODY, FrameSidecar, SidecarError
from speer_common.health import Level
from speer_common.ignition_plan import IgnitionPlan, PlanError
from speer_common.params import ParamSpec, declare
from speer_common.ros_time import now_s

# the latch releases at the spin phase of the plan's loading attitude to within this (1 sigma); the
# phase error at the tube exit is it times the spin rate (the world draws release_timing_s alike)
RELEASE_TIMING_SIGMA_S = 0.005
ODR_CHOICES = (12.5, 26.0, 52.0, 104.0, 208.0, 416.0, 833.0, 1660.0, 3330.0, 6660.0)
IN_LAUNCHER = (State.SAFE, State.PLAN_LOADED, State.ARMED)
FLIGHT_OVER = (State.SAFED, State.SCIENCE)
IN_FLIGHT = (State.LAUNCHED, State.COAST, State.BURN)  # out of the tube, not yet at rest


def _look_check(v: Any) -> str | None:
    return None if v in LOOK_NAMES else f"camera_look {v!r} is not one of {', '.join(LOOK_NAMES)}"


def _odr_check(v: Any) -> str | None:
    return None if float(v) in ODR_CHOICES else f"odr_hz {v} is not an LSM6DSOX ODR {ODR_CHOICES}"


PARAMS = (
    ParamSpec("imu_backend", "sim", "IMU backend: lsm6dsox_i2c, or a registered one (speer_sim: sim)", read_only=True),
    ParamSpec("igniter_backend", "sim", "igniter backend: gpio, or a registered one (speer_sim: sim)", read_only=True),
    ParamSpec("camera_backend", "sim", "camera backend: v4l2, none, or a registered one (speer_sim: sim)",
              read_only=True),
    ParamSpec("modem_backend", "sim", "LTE modem backend: ec25_serial, or a registered one (speer_sim: sim)",
              read_only=True),
    ParamSpec("odr_hz", 1660.0, "IMU output data rate (Hz, LSM6DSOX code)", read_only=True, check=_odr_check),
    ParamSpec("poll_hz", 100.0, "IMU reads and core steps per second (Hz)", min_value=10.0, max_value=1000.0),
    ParamSpec(
        "coast_poll_hz", 1000.0, "IMU reads per second from tube exit to ignition (Hz): the ignition waits "
        "at most one read", min_value=10.0, max_value=2000.0,
    ),
    ParamSpec("telemetry_hz", 5.0, "state reports per second (Hz)", min_value=0.1, max_value=100.0),
    ParamSpec("imu_telemetry_hz", 50.0, "raw IMU samples sent per second (Hz)", min_value=0.0, max_value=1660.0),
    ParamSpec(
        "gyro_stream_hz", 50.0, "bias-corrected gyro in the launcher, per second (Hz)", min_value=0.0, max_value=1660.0
    ),
    ParamSpec("camera_hz", 1.0, "camera frames stored and sent per second (Hz)", min_value=0.0, max_value=30.0),
    ParamSpec("flight_camera_hz", 0.0, "camera frames per second from the launch to the landing (Hz; 0: camera_hz): "
              "a scout images its descent densely and the floor it sits on rarely", min_value=0.0, max_value=30.0,
              read_only=True),
    ParamSpec("camera_look", "nadir", "in flight, each frame waits (up to one frame period) for the spin phase that "
              "points the camera nearest this launch-frame direction: nadir, forward (down the launch azimuth, "
              "camera_look_depression_deg below the horizon: a pit's lit floor and the target), or none (on the "
              "timer alone)", read_only=True, check=_look_check),
    ParamSpec("camera_look_depression_deg", 70.0, "camera_look forward: the look's angle below the horizon (deg)",
              min_value=0.0, max_value=90.0, read_only=True),
    ParamSpec("camera_look_azimuth_deg", 0.0, "camera_look forward: the look's azimuth from the launch azimuth "
              "(deg, counter-clockwise; +-90: across the coast, where frames along it have parallax)",
              min_value=-180.0, max_value=180.0, read_only=True),
    ParamSpec("modem_poll_s", 1.0, "modem status query period (s): a fault is seen within about two of these",
              min_value=0.5, max_value=600.0),
    ParamSpec("health_poll_s", 0.2, "device health judgement period (IMU WHO_AM_I due, FIFO counters, modem)",
              min_value=0.05, max_value=5.0, read_only=True),
    ParamSpec("link_key_file", "keys/sim_test_link.key", "HMAC key file (relative: the config dir)", read_only=True),
    ParamSpec("bot_id", 1, "this bot's id: its link key is derived from the key file and it (auth.bot_key)",
              min_value=1, max_value=2**32 - 1, read_only=True),
    ParamSpec(
        "link_bind_port",
        0,
        "bot UDP port (0: any; the launcher answers where authentic packets come from)",
        min_value=0,
        max_value=65535,
        read_only=True,
    ),
    ParamSpec("link_ground_host", "127.0.0.1", "launcher host", read_only=True),
    ParamSpec("link_ground_port", 47000, "launcher UDP port", min_value=1, max_value=65535, read_only=True),
    ParamSpec("allow_test_key", False, "accept the committed TEST key with real backends (bench only)",
              read_only=True),
    ParamSpec("store_dir", "/var/lib/speer/bot", "the bot's store on persistent storage (packets, files, link "
              "counters); `speer provision-bot --store DIR` writes its counters first", read_only=True),
    ParamSpec("arm_timeout_s", 120.0, "armed without a launch this long: the bot disarms itself (s)",
              min_value=1.0, max_value=3600.0, read_only=True),
    ParamSpec("link_loss_disarm_s", 10.0, "link silent this long while armed in the tube: the bot disarms (s)",
              min_value=1.0, max_value=3600.0, read_only=True),
    ParamSpec("i2c_bus", 1, "I2C bus number of the IMU", min_value=0, max_value=32, read_only=True),
    ParamSpec("i2c_address", 0x6A, "IMU I2C address", min_value=0x03, max_value=0x77, read_only=True),
    ParamSpec("imu_read_mode", "fifo", "LSM6DSOX read path", choices=("fifo", "drdy"), read_only=True),
    ParamSpec("imu_chip", "lsm6dsox", "lsm6dsox_i2c: the breakout's chip, for WHO_AM_I (0x6C / 0x6B)",
              choices=("lsm6dsox", "ism330dhcx"), read_only=True),
    ParamSpec("gpio_chip", "/dev/gpiochip0", "igniter GPIO chip", read_only=True),
    ParamSpec("igniter_line", 17, "igniter GPIO line offset", min_value=0, max_value=511, read_only=True),
    ParamSpec("fire_pulse_s", 1.0, "igniter pulse length (s)", min_value=0.05, max_value=5.0, read_only=True),
    ParamSpec("pulse_service_s", 0.02, "steady-clock period that ends the igniter pulse and retries a failed fire (s)",
              min_value=0.001, max_value=0.2, read_only=True),
    ParamSpec("camera_device", "/dev/video0", "V4L2 camera device", read_only=True),
    ParamSpec("camera_width", 160, "bot camera frame width (px; a scout for the launcher's motion stereo: 320 x 240)",
              min_value=16, max_value=4096, read_only=True),
    ParamSpec("camera_height", 120, "bot camera frame height (px)", min_value=16, max_value=4096, read_only=True),
    ParamSpec("modem_port", "/dev/ttyUSB2", "EC25 AT serial port", read_only=True),
    ParamSpec("imu_int_chip", "/dev/gpiochip0", "GPIO chip of the IMU's INT1 line (FIFO watermark)", read_only=True),
    ParamSpec("imu_int_line", -1, "GPIO line offset of the IMU's INT1 (-1: not wired, the flight loop polls the "
              "FIFO at poll_hz / coast_poll_hz)", min_value=-1, max_value=511, read_only=True),
    ParamSpec("realtime", True, "the flight loop asks for SCHED_FIFO (rt_priority) and the GC is off in the "
              "ignition window; what it got is on /diagnostics", read_only=True),
    ParamSpec("lock_memory", True, "mlockall the process when real-time (no page fault in the window)",
              read_only=True),
    ParamSpec("rt_priority", 70, "SCHED_FIFO priority of the flight loop (the ignition waiter runs one above)",
              min_value=1, max_value=98, read_only=True),
    ParamSpec("ignition_scheduler", True, "fire at the planned instant on CLOCK_MONOTONIC (clock_nanosleep + "
              "spin, inhibits confirmed then) where the IMU's clock is monotonic; the sample path fires "
              "either way", read_only=True),
)


def flight_imu_name(bot_id: int) -> str:
    return f"imu_bot{bot_id}.csv"


def flight_log_name(bot_id: int) -> str:
    """The flight log's file name on the ground: one per bot, so a campaign's logs stand side by side."""
    return f"flight_log_bot{bot_id}.json"


def _due(t: Any, next_t: float, period_s: float) -> list[int]:
    """Indices of the samples of a sorted stamp block to stream: the first at or after next_t, then
    the first at or after each previous pick + period_s."""
    out: list[int] = []
    i = int(np.searchsorted(t, next_t, side="left"))
    while i < t.size:
        out.append(i)
        i = int(np.searchsorted(t, float(t[i]) + period_s, side="left"))
    return out


class BotNode(Node):
    def __init__(self, link: Any = None, **kwargs: Any) -> None:
        """link: an already built endpoint (tests); default: a BotLink from the link_* parameters."""
        kwargs.setdefault("namespace", "/bot")
        super().__init__("bot_node", **kwargs)
        self.params = declare(self, PARAMS)
        p = self.params
        self.diagnostics = DiagnosticsPublisher(self, "bot", "bot_node")
        self.health = self.diagnostics.health
        self.imu_health = self.diagnostics.add_status("imu", f"imu ({p['imu_backend']})")
        self.modem_health = self.diagnostics.add_status("modem", f"modem ({p['modem_backend']})")
        self.modem_judge = ModemHealth()
        self.core = FlightCore(CoreConfig(odr_hz=float(p["odr_hz"])))
        self.attitude = AttitudeEstimator(ErrorModel(calibration_s=self.core.cfg.calibration_s))
        self._attitude_exit_t = math.nan
        self._pushed = threading.Event()  # a pushing IMU backend's block is readable
        self.protection = SelfProtection(ProtectionConfig(float(p["arm_timeout_s"]), float(p["link_loss_disarm_s"])))
        self.link = link if link is not None else self._make_link()
        self.imu = self._make_imu()
        self.igniter = self._make_igniter()
        self.pulse = self._make_pulse()
        self.camera = self._make_camera()
        self.modem = self._make_modem()
        self.rssi_dbm = math.nan
        self.registration = 0
        self._last_reason = ""
        self._next_rate_t = -math.inf
        self._next_imu_t = -math.inf
        self._camera_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="bot_camera")
        self._camera_job: Future[Any] | None = None
        self._camera_meta: dict[str, Any] = {}  # the capture's start: IMU time, state, attitude
        self._modem_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="bot_modem")
        self._modem_job: Future[Any] | None = None
        self._fast_poll = False
        self._frames = 0
        self._log_sent = False
        self.imu_record = FlightImuRecord()
        self.loop_health = self.diagnostics.add_status("flight_loop", "flight loop")
        self.loop = self._make_loop()
        self._drain_guard = self.create_guard_condition(self._drain)
        self.timer_poll = self.create_timer(1.0 / float(p["poll_hz"]), self.on_service)
        self.timer_telemetry = self.create_timer(1.0 / float(p["telemetry_hz"]), self.on_telemetry)
        self.timer_camera = self.create_timer(1.0 / max(float(p["camera_hz"]), 0.01), self.on_camera)
        self._last_rate = np.full(3, np.nan)  # the latest bias-corrected body rate (the look phase's spin)
        # the flight frames' look, launch frame (its parameters are read-only: fixed for the node's life)
        self._look = look_direction(str(p["camera_look"]), float(p["camera_look_depression_deg"]),
                                    float(p["camera_look_azimuth_deg"]))
        self.timer_look = self.create_timer(1.0, self._on_look)  # one-shot: a capture at its spin phase
        self.timer_look.cancel()
        self._look_pending = False
        self.timer_modem = self.create_timer(float(p["modem_poll_s"]), self.on_modem)
        self.timer_health = self.create_timer(float(p["health_poll_s"]), self.on_health)
        self.health.ok("bot_node up: igniter safe, core SAFE")
        self._report_link()
        self._report_rt(self.loop.start())

    def _real_backends(self) -> list[str]:
        p = self.params
        real = {"imu_backend": "lsm6dsox_i2c", "igniter_backend": "gpio", "camera_backend": "v4l2",
                "modem_backend": "ec25_serial"}
        return [f"{k}={p[k]}" for k, v in real.items() if str(p[k]) == v]

    def _report_link(self) -> None:
        """Key and provisioning on /diagnostics (an unprovisioned bot refuses every command: ERROR)."""
        key = getattr(self.link, "key", None)
        if key is not None:
            self.health.set_value("key", key.describe())
            self.health.set_value("key_fingerprint", key.fingerprint)
            self.health.set_value("test_key", str(key.is_test_key).lower())
        if getattr(self.link, "provisioned", True) is False:
            self.health.error("Unprovisioned", str(self.link.unprovisioned_reason))

    # --- construction ------------------------------------------------------------------------------
    def _make_link(self) -> Any:
        from speer_bot.link import BotLink, BotLinkConfig
        from speer_common.link.auth import bot_key, load_key, refuse_test_key
        from speer_common.link.errors import LinkError

        p = self.params
        try:
            key = bot_key(load_key(str(p["link_key_file"])), int(p["bot_id"]))
            refuse_test_key(key, self._real_backends(), bool(p["allow_test_key"]))
            cfg = BotLinkConfig(
                store_dir=Path(str(p["store_dir"])),
                bind_port=int(p["link_bind_port"]),
                ground_host=str(p["link_ground_host"]),
                ground_port=int(p["link_ground_port"]),
            )
            return BotLink(key, cfg)
        except (LinkError, OSError) as exc:
            raise StartupError(f"bot link: {exc}") from exc

    def _make_imu(self) -> ImuBackend:
        p = self.params
        name = str(p["imu_backend"])
        imu = IMU_BACKENDS.create(
            name,
            node=self,
            on_data_ready=self._wake_loop,  # a pushed block wakes the flight loop, as INT1 does
            health=self.health,
            odr_hz=float(p["odr_hz"]),
            bus=int(p["i2c_bus"]),
            address=int(p["i2c_address"]),
            mode=str(p["imu_read_mode"]),
            chip=str(p["imu_chip"]),
            int_chip=str(p["imu_int_chip"]),
            int_line=int(p["imu_int_line"]),
        )
        try:
            imu.configure()
            imu.activate()
        except BackendError as exc:
            raise StartupError(f"IMU backend {name}: {exc}") from exc
        return imu

    def _make_igniter(self) -> IgniterBackend:
        p = self.params
        name = str(p["igniter_backend"])
        ign = IGNITER_BACKENDS.create(
            name,
            node=self,
            chip=str(p["gpio_chip"]),
            line=int(p["igniter_line"]),
            pulse_s=float(p["fire_pulse_s"]),
        )
        try:
            ign.configure()
            ign.safe()
        except BackendError as exc:
            raise StartupError(f"igniter backend {name}: {exc}") from exc
        return ign

    def _make_pulse(self) -> FirePulse:
        """The pulse's end and a failed fire's retries on a steady-clock timer of this node: neither
        sim time nor the IMU's sample time (both stop when the IMU freezes) can hold the line on."""
        from rclpy.clock import Clock, ClockType

        pulse = FirePulse(self.igniter, float(self.params["fire_pulse_s"]))
        self.timer_pulse = self.create_timer(float(self.params["pulse_service_s"]), self.on_pulse,
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))
        return pulse

    def _make_loop(self) -> FlightLoop:
        """The flight loop's thread: woken by a pushing backend's block, by the IMU's INT1 edge
        (`wait_ready`), or at worst after the poll period; it fires on the core's order and, with a
        monotonic IMU clock, at the planned instant."""
        p = self.params
        if self.imu.pushes_samples:
            def wait(timeout_s: float) -> None:
                if self._pushed.wait(timeout_s):
                    self._pushed.clear()
        else:
            def wait(timeout_s: float) -> None:
                ready = getattr(self.imu, "wait_ready", None)
                if ready is not None:
                    ready(timeout_s)
                else:  # nothing sets it: the period passes
                    self._pushed.wait(timeout_s)
        clock_map = getattr(self.imu, "clock_map", None) if bool(p["ignition_scheduler"]) else None
        # the backend looked up at each read: a tester may swap the IMU under a running node
        return FlightLoop(self.core, lambda: self.imu.read(), self._fire_now, wait, notify=self._drain_guard_trigger,
                          clock_map=clock_map, period_s=1.0 / float(p["poll_hz"]), realtime=bool(p["realtime"]),
                          lock_memory=bool(p["lock_memory"]), priority=int(p["rt_priority"]))

    def _wake_loop(self) -> None:
        self._pushed.set()

    def _drain_guard_trigger(self) -> None:
        guard = getattr(self, "_drain_guard", None)
        if guard is not None:
            guard.trigger()

    def _fire_now(self, t_s: float) -> bool:
        """The flight loop's fire (its thread, under its fire lock): a simulated IMU's samples reach
        the node after the world made them, so the igniter fires this node's latency after the
        sample, as a real one does after its interrupt."""
        t_fire = t_s + self.imu.read_latency_s(t_s, now_s(self.get_clock()))
        return self.pulse.fire(t_fire)

    def _report_rt(self, rt: Any) -> None:
        h = self.loop_health
        h.set_value("fifo", rt.fifo_reason)
        h.set_value("memlock", rt.memlock_reason)
        h.set_value("ignition_scheduler", "on" if self.loop.clock_map is not None else
                    "off (no monotonic IMU clock: the sample path fires)")
        warnings = rt.warnings()
        if warnings:
            h.set_level(Level.WARN, "; ".join(warnings))
            self.get_logger().warning("flight loop: " + "; ".join(warnings))
        else:
            h.set_level(Level.OK, f"flight loop real-time: {rt.fifo_reason}")

    def on_pulse(self) -> None:
        with self.loop.fire_lock:
            self.pulse.service(self.core.last_t)
        for text in self.pulse.take_events():
            if text.startswith("IGNITER FAILED"):
                self.health.error("IgniterFailed", text)
            else:
                self.health.error("IgniterRetry", text, level=Level.WARN)
            self.get_logger().error(text)
        self.health.set_value("igniter/attempts", self.pulse.attempts)
        self.health.set_value("igniter/failures", self.pulse.failures)
        self.health.set_value("igniter/energized", str(self.pulse.energized).lower())
        if not self.pulse.active:  # nothing to end or retry: the timer sleeps until the next fire
            self.timer_pulse.cancel()

    def _make_camera(self) -> CameraBackend | None:
        p = self.params
        name = str(p["camera_backend"])
        if name == "none":
            return None
        cam = CAMERA_BACKENDS.create(name, node=self, device=str(p["camera_device"]), width=int(p["camera_width"]),
                                     height=int(p["camera_height"]))
        try:
            cam.configure()
        except BackendError as exc:  # a dead camera must not ground the bot: report it, fly without
            self.health.error(type(exc).__name__, f"camera {name}: {exc}")
            return None
        return cam

    def _make_modem(self) -> Any:
        from speer_bot.drivers.ec25.backends import MODEM_BACKENDS

        p = self.params
        name = str(p["modem_backend"])
        modem = MODEM_BACKENDS.create(name, node=self, port=str(p["modem_port"]))
        try:
            modem.configure()
        except BackendError as exc:  # telemetry flies without RSSI; the link itself is UDP
            self.health.error(type(exc).__name__, f"modem {name}: {exc}")
        return modem

    # --- timers --------------------------------------------------------------------------------------
    def on_poll(self) -> None:
        """A tester's schedIn: step what the IMU holds now (as the flight loop's thread would), then
        the executor's share. The node's own timer runs only on_service."""
        self.loop.step_once()
        self.on_service()

    def on_service(self) -> None:
        """The executor's share of the flight: the stepped blocks, the igniter's IMU-time service,
        a finished frame, the link."""
        self._drain()
        with self.loop.fire_lock:
            self.igniter.service(self.core.last_t)
            self.pulse.service(self.core.last_t)
        self._collect_frame()
        self._serve_link()

    def _drain(self) -> None:
        for block in self.loop.take_blocks():
            self._after_step(block)
        if self.pulse.active and self.timer_pulse.is_canceled():  # the ignition waiter fired
            self.timer_pulse.reset()
            self.on_pulse()

    def _after_step(self, b: LoopBlock) -> None:
        if b.read_error is not None:
            self.health.error(type(b.read_error).__name__, f"IMU read: {b.read_error}")
            return
        if b.block_error is not None:
            self.health.error(type(b.block_error).__name__, f"IMU block refused: {b.block_error}")
            for tr in b.transitions:  # a broken clock disarms or safes: published like any other
                self._on_transition(tr)
            return
        self.imu_record.add(b.t, b.a, b.g)
        with self.loop.core_lock:
            self._track_attitude(b.t, b.g, b.calibrations_before)
        if b.ignition is not None:
            if b.fired and self.pulse.attempts == 1:
                self.health.count("ignitions")
            self.timer_pulse.reset()  # the steady timer runs while the pulse window is open
            self.on_pulse()  # a failed attempt is reported now; the steady timer retries it
        for tr in b.transitions:
            self._on_transition(tr)
        self._stream(b.t, b.a, b.g)

    def _track_attitude(self, t: Any, g: Any, calibrations_before: int) -> None:
        """A new gyro calibration: the bot was at rest in the loader at its end, in the plan's loading
        attitude (the aim step put it there before calibrate_gyro); then every sample after it."""
        if self.core.gyro_calibrations != calibrations_before:
            plan = self.core.plan
            try:
                self.attitude.reset(self.core.gyro_calibration_t, plan.loading_attitude if plan is not None else None)
            except AttitudeError as exc:  # the plan validated it: only a corrupted plan gets here
                self.health.error(type(exc).__name__, f"attitude reset: {exc}")
        exit_t = float(self.core.exit_t)
        if math.isfinite(exit_t) and exit_t != self._attitude_exit_t:
            # out of the tube: by the loader's and the latch's contract the bot leaves it in the plan's
            # loading attitude (the latch is phased to the spin), whatever phase the gyro integrated
            # in the wheels (speer_common/loading.py; the world's release models it so)
            self._attitude_exit_t = exit_t
            plan = self.core.plan
            i = int(np.searchsorted(np.asarray(t, dtype=float), exit_t))
            w = self.core.corrected_gyro(np.asarray(g, dtype=float)[min(i, len(g) - 1)][None, :])[0]
            phase = float(np.linalg.norm(w)) * RELEASE_TIMING_SIGMA_S
            self.attitude.anchor_at_exit(exit_t, exit_t, plan.loading_attitude if plan is not None else None, w, phase)
        try:
            w = self.core.corrected_gyro(g)
            self.attitude.update(t, w)
            if len(w):
                self._last_rate = np.asarray(w[-1], dtype=float)
        except AttitudeError as exc:
            self.health.error(type(exc).__name__, f"attitude: {exc}")

    def _stream(self, t: Any, a: Any, g: Any) -> None:
        """Every sample due in this block, one per stream period (a block spans as many periods as the
        poll timer lagged: on a loaded Pi or at sim time-scale a poll reads many, and the spin loop
        needs the stream's rate, not the poll's)."""
        from speer_common.link.packets import ImuSample, RateSample

        p = self.params
        rate_hz, imu_hz = float(p["gyro_stream_hz"]), float(p["imu_telemetry_hz"])
        if rate_hz > 0 and self.core.state in IN_LAUNCHER and self.core.gyro_calibrated:
            wc = self.core.corrected_gyro(g)
            for i in _due(t, self._next_rate_t, 1.0 / rate_hz):
                self.link.send_rate(RateSample(float(t[i]), (float(wc[i, 0]), float(wc[i, 1]), float(wc[i, 2]))))
                self._next_rate_t = float(t[i]) + 1.0 / rate_hz
        if imu_hz > 0:
            for i in _due(t, self._next_imu_t, 1.0 / imu_hz):
                acc, gyr = a[i], g[i]
                self.link.send_imu(ImuSample(float(t[i]), tuple(map(float, acc)), tuple(map(float, gyr))))  # type: ignore[arg-type]
                self._next_imu_t = float(t[i]) + 1.0 / imu_hz

    def _on_transition(self, tr: Transition) -> None:
        self._last_reason = tr.reason
        if tr.new == State.LAUNCHED:
            self.imu_record.start(tr.t_s)
        # (a backend that pushes its blocks is read on arrival: the poll timer only serves the link)
        fast = tr.new in (State.LAUNCHED, State.COAST)
        if fast != self._fast_poll:  # read the FIFO fast while an ignition may be due, slow otherwise
            self._fast_poll = fast
            self.loop.period_s = 1.0 / float(self.params["coast_poll_hz" if fast else "poll_hz"])
        flight_hz = float(self.params["flight_camera_hz"])
        if flight_hz > 0.0 and (tr.new in IN_FLIGHT) != (tr.old in IN_FLIGHT):
            hz = flight_hz if tr.new in IN_FLIGHT else max(float(self.params["camera_hz"]), 0.01)
            self.timer_camera.timer_period_ns = round(1e9 / hz)
            self.timer_camera.reset()
        self.get_logger().info(f"{tr.old.name} -> {tr.new.name} at {tr.t_s:.4f} s: {tr.reason}")
        self.on_telemetry()
        if tr.new in FLIGHT_OVER and not self._log_sent:
            self._send_flight_log()

    def _send_flight_log(self) -> None:
        with self.loop.core_lock:
            log = self._flight_log()
        try:
            self.link.store_file(flight_log_name(int(self.params["bot_id"])),
                                 json.dumps(log, indent=2, allow_nan=True).encode())
            self._log_sent = True
            if self.imu_record.recording:  # the samples the core flew on, for the ground's replay
                self.link.store_file(flight_imu_name(int(self.params["bot_id"])), self.imu_record.csv())
        except OSError as exc:
            self.health.error(type(exc).__name__, f"flight log: {exc}")

    def _flight_log(self) -> dict[str, Any]:
        ign = self.core.ignition
        return {
            "bot_id": int(self.params["bot_id"]),
            "transitions": [x.to_dict() for x in self.core.log],
            "inhibit_events": [{"t_s": ts, "inhibit": n, "reason": r} for ts, n, r in self.core.inhibit_log],
            "counters": self.core.status().counters,
            # what the IMU saw of the burn: the igniter's real delay and the delta-v delivered
            "burn": {k: (v if math.isfinite(v) else None) for k, v in self.core.burn_measurement().items()},
            "igniter_lead_s": ign.igniter_lead_s if ign is not None else None,
            "gyro_bias_radps": [float(v) for v in self.core.gyro_bias],  # for the ground's replay of imu_bot<id>.csv
            # the ignition waiter's word on each planned instant (fired, how far from it, or why not)
            "scheduled_fires": [{"fire_imu_s": o.fire_imu_s, "fired": o.fired, "error_ns": o.error_ns,
                                 "reason": o.reason} for o in self.loop.outcomes],
        }

    def _serve_link(self) -> None:
        from speer_common.link.errors import LinkError

        try:
            cmds = self.link.poll()
        except (LinkError, OSError) as exc:
            self.health.error(type(exc).__name__, f"link poll: {exc}")
            return
        except Exception as exc:  # noqa: BLE001 - the flight process outlives any link fault
            self.health.error(type(exc).__name__, f"link poll failed: {exc}")
            return
        self._protect()
        for cmd in cmds:
            with self.loop.core_lock:
                self._command(cmd)
        if cmds:
            self.loop.refresh()  # a disarm or a trim reaches a waiting scheduled fire at once

    def _command(self, cmd: Any) -> None:
        """One verified command against the core (under its lock), answered once."""
        from speer_common.link.commands import Arm, Disarm, PlanUpload, TrimCommand

        checksum = ""
        res: Any = None
        if isinstance(cmd, PlanUpload):
            try:
                res = self.core.load_plan(IgnitionPlan.from_dict(cmd.plan))
            except PlanError as exc:
                self.core.counters["plans_refused"] += 1
                ok, why = False, f"plan refused: {exc}"
            else:
                ok, why, checksum = res.accepted, res.reason, res.checksum
        elif isinstance(cmd, Arm):
            res = self.core.arm(cmd.plan_id)
            ok, why, checksum = res.accepted, res.reason, res.checksum
        elif isinstance(cmd, Disarm):
            res = self.core.disarm()
            ok, why = res.accepted, res.reason
        elif isinstance(cmd, TrimCommand):
            res = self.core.trim(cmd.plan_id, cmd.ignition_time_s, cmd.trim_s)
            ok, why = res.accepted, res.reason
        else:
            return
        inh = self.core.inhibits()
        self.link.ack(
            cmd,
            ok,
            why,
            plan_checksum=checksum or self.core.plan_checksum,
            state=int(self.core.state),
            armed=inh.armed,
            launch_detected=inh.launch_detected,
            free_fall_confirmed=inh.free_fall_confirmed,
        )
        self.health.count("commands_accepted" if ok else "commands_refused")
        tr = getattr(res, "transition", None) if ok else None
        if tr is not None:
            self._on_transition(tr)

    def _protect(self) -> None:
        with self.loop.core_lock:
            why = self.protection.check(self.core.state, self.core.pulse_in_progress, time.monotonic(),
                                        getattr(self.link, "last_heard_s", None))
            if why is None:
                return
            res = self.core.disarm(reason=f"self-disarm: {why}")
        self.loop.refresh()
        self.health.count("self_disarms")
        self.health.error("SelfDisarm", why, level=Level.WARN)
        if res.transition is not None:
            self._on_transition(res.transition)

    def on_telemetry(self) -> None:
        from speer_common.link.packets import StateReport

        with self.loop.core_lock:
            st = self.core.status()
            held = self.core.held_inhibit()
        inh = st.inhibits
        report = StateReport(
            bot_time_s=st.t_s if math.isfinite(st.t_s) else 0.0,
            state=int(st.state),
            plan_id=st.plan_id,
            armed=inh.armed,
            launch_detected=inh.launch_detected,
            free_fall_confirmed=inh.free_fall_confirmed,
            free_fall_duration_s=inh.free_fall_duration_s,
            launch_pulse_peak_mps2=inh.launch_pulse_peak_mps2,
            time_since_launch_s=st.time_since_exit_s,
            measured_launch_speed_mps=st.measured_launch_speed_mps,
            ignition_time_s=st.ignition_time_s,
            spin_rate_radps=st.spin_rate_radps,
            battery_voltage_v=math.nan,
            rssi_dbm=self.rssi_dbm,
            registration_status=self.registration,
            last_safing_reason=inh.last_safing_reason,
            transition_reason=self._last_reason,
        )
        self.link.send_state(report)
        for k, v in st.counters.items():
            self.health.set_value(f"core/{k}", v)
        for k, v in sorted(getattr(self.link, "stats", {}).items()):
            self.health.set_value(f"link/{k}", v)
        self.health.set_value("state", st.state.name)
        self.health.set_value("held_inhibit", held or "none")
        for k, v in self.loop.counters.items():
            self.loop_health.set_value(f"count/{k}", v)
        if self.loop.outcomes:
            o = self.loop.outcomes[-1]
            err = f"{o.error_ns / 1e3:+.1f} us" if o.error_ns is not None else "not fired"
            self.loop_health.set_value("last_schedule", f"{err}: {o.reason}")

    def on_camera(self) -> None:
        """Start a capture on the camera's own thread (a capture takes tens to hundreds of ms: a v4l2
        read, the sim render): the IMU path, whose samples time the ignition, never waits for it."""
        self._collect_frame()
        if (
            self.camera is None
            or float(self.params["camera_hz"]) <= 0.0
            or self.core.state in (State.SAFE, State.PLAN_LOADED)
            or self._camera_job is not None
            or not math.isfinite(self.core.last_t)  # no IMU time to stamp the frame with yet
            or self.loop.quiet(self.core.last_t)  # the ignition is near: the GIL stays free for its waiter
            or self._look_pending
        ):
            return
        delay = self._look_delay()
        if delay is None:
            self._start_capture()
            return
        self._look_pending = True
        self.health.count("camera_frames_phased")
        self.timer_look.timer_period_ns = max(1, round(delay * 1e9))
        self.timer_look.reset()

    def _look_delay(self) -> float | None:
        """Seconds to the spin phase that points the camera at `camera_look` within one frame period,
        or None: capture now (not in flight, no attitude, no spin, or the phase is now)."""
        look = self._look
        if look is None or self.core.state not in IN_FLIGHT:
            return None
        est = self.attitude.latest()
        if est is None:
            return None
        hz = float(self.params["flight_camera_hz"]) or float(self.params["camera_hz"])
        phase = delay_to_look(est.q_wxyz, self._last_rate, BORESIGHT_BODY, look, horizon_s=1.0 / max(hz, 0.01))
        if phase is None or phase.delay_s < 2e-3:
            return None
        if self.loop.quiet(self.core.last_t + phase.delay_s):  # it would open within the ignition's quiet
            return None
        return phase.delay_s

    def _on_look(self) -> None:
        self.timer_look.cancel()
        self._look_pending = False
        if self._camera_job is None and not self.loop.quiet(self.core.last_t):
            self._start_capture()

    def _start_capture(self) -> None:
        if self.camera is None:
            return
        self._camera_meta = self._capture_meta()
        self._camera_job = self._camera_pool.submit(self.camera.read)

    def _capture_meta(self) -> dict[str, Any]:
        """What the sidecar says of the capture's start: the IMU sample time now, and the state and
        attitude then (the frame's exposure starts with the read)."""
        with self.loop.core_lock:
            st, t = self.core.status(), self.core.last_t
        est = self.attitude.attitude_at(t)
        return {
            "imu_time_s": t,
            "t_since_separation_s": t - st.exit_t_s if math.isfinite(st.exit_t_s) else None,
            "state": st.state.name,
            "plan_id": st.plan_id if self.core.plan is not None else None,
            "attitude_wxyz": est.q_wxyz if est is not None else None,
            "attitude_sigma_rad": est.sigma_rad if est is not None else None,
        }

    def _collect_frame(self) -> None:
        """A finished capture is stored and sent from the node's thread (the link is not shared)."""
        job = self._camera_job
        if job is None or not job.done():
            return
        self._camera_job = None
        try:
            frame = job.result()
        except BackendError as exc:
            self.health.error(type(exc).__name__, f"camera: {exc}")
            return
        if frame is not None:
            name = f"cam0_{self._frames:06d}"
            self.link.store_jpeg(f"{name}.jpg", frame)
            self._frames += 1
            try:
                meta = FrameSidecar(image=f"{name}.jpg", bot_id=int(self.params["bot_id"]),
                                    width=int(frame.shape[1]), height=int(frame.shape[0]), **self._camera_meta)
                self.link.store_file(f"{name}.json", meta.to_json())
            except (SidecarError, OSError) as exc:
                self.health.error(type(exc).__name__, f"frame sidecar {name}: {exc}")

    def on_modem(self) -> None:
        """Start a status query on the modem's own thread (a silent modem takes its timeouts there)."""
        self._collect_modem()
        if self._modem_job is None:
            self.modem_judge.started(time.monotonic())
            self._modem_job = self._modem_pool.submit(self.modem.read_status)

    def _collect_modem(self) -> None:
        job = self._modem_job
        if job is None or not job.done():
            return
        self._modem_job = None
        try:
            status = job.result()
        except BackendError as exc:
            self.health.error(type(exc).__name__, f"modem: {exc}")
            self.modem_judge.failed(str(exc), timed_out=isinstance(exc, ModemTimeoutError))
            return
        self.modem_judge.finished(status)
        self.rssi_dbm, self.registration = float(status.rssi_dbm), int(status.registration_status)

    def on_health(self) -> None:
        """Every device's condition, in every flight state: idle faults are on /diagnostics within a poll."""
        now = time.monotonic()
        check = getattr(self.imu, "device_health", None)
        if check is not None:
            level, why = check(now)
        else:  # a simulated IMU has no chip to ask
            level, why = Level.OK, f"{self.params['imu_backend']}: no device checks"
        self.imu_health.set_level(level, why)
        for k, v in dict(getattr(self.imu, "counters", {})).items():
            self.imu_health.counters[k] = int(v)
        self._collect_modem()
        level, why = self.modem_judge.condition(now, getattr(self.modem, "last_answer_s", None))
        self.modem_health.set_level(level, why)
        self.modem_health.set_value("rssi_dbm", f"{self.rssi_dbm:.0f}")
        self.modem_health.set_value("registration_status", self.registration)
        self.diagnostics.publish_if_changed()

    def destroy_node(self) -> None:
        """Stop the flight loop (and any scheduled fire), then safe the igniter line, whatever else fails."""
        try:
            self.loop.stop()
            with self.loop.fire_lock:
                self.pulse.safe()
            self.igniter.close()
        finally:
            self._camera_pool.shutdown(wait=True, cancel_futures=True)
            self._modem_pool.shutdown(wait=True, cancel_futures=True)
            for dev in (self.imu, self.camera, self.modem):
                if dev is not None:
                    try:
                        dev.close()
                    except BackendError as exc:
                        self.get_logger().warning(f"close: {exc}")
            if hasattr(self.link, "close"):
                self.link.close()
            super().destroy_node()


def main(args: list[str] | None = None) -> int:
    from speer_common.node_main import run_node

    return run_node(BotNode, args)
