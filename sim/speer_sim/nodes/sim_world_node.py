"""sim_world: owns ground truth during a simulated mission and publishes /clock.

ROS interface (names relative to the node's namespace unless absolute; SI units, sim time):
- Subscribes `sim/actuator_events` (speer_msgs/ActuatorEvent). Release and ignition take effect at
  their `header.stamp` (sim time), exactly, whatever the tick: the world integrates to the stamp,
  applies the event and integrates on. Configuration events (elevation, preload -- accepted again
  and again as the stepper moves --, wheels, loading attitude, reset) take effect on arrival, at the
  integrated time, whatever their stamp (the launcher's state matters at the release). Refused, with
  a reason logged (throttled) and counted on /diagnostics (`count/rejected_events`,
  `count/refused_<reason>`, errors by exception name), the world running on: a release or ignition
  stamped zero (`unstamped`); any stamp behind the integrated state (`past`: the world never
  rewinds; except an ignition up to `max_ignition_replay_s` behind it, which the world replays from
  a coast snapshot and applies exactly at its stamp, counted as `count/replayed_ignitions`: the bot
  decides from samples the world already integrated), more than `max_event_age_s` behind now
  (`stale`) or more than `max_event_lead_s` ahead
  (`far_future`); non-finite or impossible values, an elevation outside the launcher's range, wheel
  speeds beyond twice the servo limit (`bad_value`, `missing_value`); an event impossible when its
  stamp comes (`in_tube`: ignition before separation, `not_launched`, `released`: a second release
  before EVENT_RESET, `ignition_refused`). Wheel speeds between the servo limit and twice it
  saturate at the limit (`count/saturated_wheel_commands`).
- Publishes `/clock` (rosgraph_msgs/Clock) every tick, then the truth at the integrated time, which
  runs `physics_lag_ticks` nominal ticks (default 2) behind /clock and stamps the truth messages:
  `sim/bot_pose` (geometry_msgs/PoseStamped, frame "terrain"), `sim/bot_twist`
  (geometry_msgs/TwistStamped: linear in the terrain frame, angular in body axes), `sim/bot_phase`
  (std_msgs/String: loaded, flying, landed), `sim/imu_truth` (sensor_msgs/Imu, body frame "bot", no
  noise), `sim/range_truth` (sensor_msgs/Range along the sensor head's rangefinder beam at its survey pointing),
  `sim/imu_samples` (speer_msgs/ImuSamples: every true IMU sample t = k / imu_odr_hz passed in the
  tick, body frame "bot", noise-free; for the bot's sim IMU backend, which adds the LSM6DSOX model of
  speer_sim/sensors/imu_model.py; in the wheels (spin with slip), in the stroke, in flight, landed),
  `sim/launcher_joints` (sensor_msgs/JointState, latched: the spring's compression, the wheels'
  true speeds, the elevation and the rover's heading, on change: what the launcher's hardware holds
  whatever its software does, adopted by a restarted launcher's sim backends),
  `sim/launch_truth` (speer_msgs/LaunchTruth, latched: transient local, depth 1; release and
  separation stamps, exit velocity in the launch frame, body rate at separation; re-published with
  the ignition and with the touchdown filled in).
- Serves `sim/ray_cast` (speer_msgs/RayCast: any ray into the terrain, for sensor backends;
  frame_id "" or "terrain": terrain frame; "launcher": the launch frame at the rover's current
  azimuth, the world rotates; anything else is answered as no hit, `count/rejected_ray_casts`).
- ActuatorEvent EVENT_SET_AZIMUTH (value[0] rad, terrain frame) turns the rover: the launch plane of
  the next release (a configuration event; refused with a bot released, `count/refused_released`).
- Parameters: `scenario`, `seed`, `noise`, `imu_odr_hz`, `clock_mode`, `physics_lag_ticks`,
  `use_sim_time` read-only;
  `tick_hz` (the timer is rebuilt on set), `time_scale`, `max_event_age_s`, `max_event_lead_s`,
  `max_ignition_replay_s`
  settable, each checked against its range on set (a refused set is counted as
  `count/refused_parameter_sets`; the world keeps running).

Clock (`clock_mode`): `realtime` (default) advances sim time each tick by the wall time elapsed
since the last tick (monotonic) times `time_scale`, so a late tick catches up instead of slowing the
sim; `lockstep` advances exactly `time_scale / tick_hz` per tick whatever the wall clock does
(deterministic, for tests and benchmarks; sim time then runs slower than time_scale if ticks are
late). `now` for the stamp checks is the last tick's sim time plus, in realtime, the elapsed wall
time times time_scale. The world integrates `physics_lag_ticks` x time_scale / tick_hz behind
/clock: a sender whose timer fires on /clock (up to a tick late) and stamps its ignition with that
/clock time still stamps ahead of the integrated state, so the event lands at its stamp instead of
being refused as past (0 ticks: the world at /clock itself, and such events are refused). The node
publishes /clock, so it refuses to start with `use_sim_time:=true` (it would wait for its own
clock). The flight is stepped incrementally (world.py): no callback re-integrates it, so a tick
costs one tick's worth of integration (bench/bench_sim_world.py).

Frames: "terrain" is the scenario's frame (origin at the tube exit, z up; terrain, target and ray
casts), the launch frame of the plan rotated by the launcher's azimuth about z. The loading attitude
event is a launch-frame command, as the plan gives it (world.py, spin_transfer.py).
`noise` (default true): false releases the bot with the truth's rated spring losses and no wheel slip
(world.py); the noise-free world Monte Carlo flies with Draws.none.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from rclpy.node import Node

from speer_common.diagnostics import DiagnosticsPublisher
from speer_common.errors import StartupError
from speer_common.health import Level
from speer_common.params import ParamSpec, declare, validate
from speer_sim.world import scenario
from speer_sim.world.world import ActuatorEventError, EventPolicy, SimWorld

RAY_CAST_DEFAULT_MAX_M = 500.0
TERRAIN_FRAME = "terrain"  # the world's truth frame (see the module docstring)
LAUNCH_FRAME = "launcher"  # RayCast frame_id of the launch frame at the rover's current azimuth
CLOCK_MODES = ("realtime", "lockstep")

PARAMS = (
    ParamSpec("scenario", "test_pit_40m", "scenario name in config/scenarios or a YAML path", read_only=True),
    ParamSpec("seed", 0, "random seed of the world's noise draws", min_value=0, max_value=2**31 - 1, read_only=True),
    ParamSpec(
        "noise",
        True,
        "draw the scenario's spring-loss and wheel-slip noise per bot (false: noise-free truth)",
        read_only=True,
    ),
    ParamSpec(
        "tick_hz", 100.0, "ticks per wall second (Hz); the timer is rebuilt on set", min_value=1.0, max_value=2000.0
    ),
    ParamSpec("time_scale", 1.0, "sim seconds per wall second", min_value=0.01, max_value=100.0),
    ParamSpec(
        "clock_mode",
        "realtime",
        "realtime: sim time += elapsed wall time x time_scale per tick; lockstep: += time_scale / tick_hz",
        choices=CLOCK_MODES,
        read_only=True,
    ),
    ParamSpec(
        "max_event_age_s",
        5.0,
        "events stamped more than this behind now are refused (sim s)",
        min_value=0.0,
        max_value=60.0,
    ),
    ParamSpec(
        "max_ignition_replay_s",
        0.25,
        "an ignition stamped up to this far behind the integrated state is replayed from the coast (sim s; 0: refused)",
        min_value=0.0,
        max_value=2.0,
    ),
    ParamSpec(
        "max_event_lead_s",
        120.0,
        "events stamped more than this ahead of now are refused (sim s)",
        min_value=0.0,
        max_value=3600.0,
    ),
    ParamSpec(
        "physics_lag_ticks",
        2,
        "the world integrates this many nominal ticks behind /clock, so an event stamped at /clock's now "
        "(a sender's timer fires a tick late at most) still lies ahead of the integrated state",
        min_value=0,
        max_value=100,
        read_only=True,
    ),
    ParamSpec(
        "imu_odr_hz", 1660.0, "sample rate of sim/imu_samples (Hz)", min_value=12.5, max_value=6660.0, read_only=True
    ),
)
JOINTS_PERIOD_S = 0.2  # sim s between launcher-state messages while the hardware moves

EVENT_NAMES = {0: "elevation", 1: "preload", 2: "wheels", 3: "attitude", 4: "release", 5: "ignite", 6: "reset",
               7: "azimuth"}


def _seconds(stamp: Any) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def _stamp(t_s: float) -> Any:
    """builtin_interfaces/Time of a sim time (s), rounded to the nanosecond."""
    from builtin_interfaces.msg import Time

    ns = round(t_s * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class SimWorldNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("sim_world", **kwargs)
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState, Range
        from speer_msgs.msg import ActuatorEvent, ImuSamples, LaunchTruth
        from speer_msgs.srv import RayCast
        from std_msgs.msg import String

        if bool(self.get_parameter("use_sim_time").value):
            raise StartupError("sim_world publishes /clock itself: start it without use_sim_time:=true")
        self.params = declare(self, PARAMS)
        self.add_pre_set_parameters_callback(self._before_set_parameters)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        try:
            sc = scenario.load(str(self.params["scenario"]))
        except scenario.ScenarioError as exc:
            raise StartupError(str(exc)) from exc
        self.world = SimWorld(
            sc,
            int(self.params["seed"]),
            noise=bool(self.params["noise"]),
            imu_odr_hz=float(self.params["imu_odr_hz"]),
            policy=self._policy(),
        )
        self.diagnostics = DiagnosticsPublisher(self, "world", "sim_world")
        self.diagnostics.health.ok(f"scenario {sc.name}")
        self.sim_time_s = 0.0
        self.worst_tick_s = 0.0
        self._saturated_seen = 0
        self._last_wall = time.monotonic()
        self._Event = ActuatorEvent
        self.clock_pub = self.create_publisher(Clock, "/clock", 10)
        self.pose_pub = self.create_publisher(PoseStamped, "sim/bot_pose", 10)
        self.twist_pub = self.create_publisher(TwistStamped, "sim/bot_twist", 10)
        self.phase_pub = self.create_publisher(String, "sim/bot_phase", 10)
        self.imu_pub = self.create_publisher(Imu, "sim/imu_truth", 10)
        self.range_pub = self.create_publisher(Range, "sim/range_truth", 10)
        self.imu_samples_pub = self.create_publisher(ImuSamples, "sim/imu_samples", 1000)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.launch_truth_pub = self.create_publisher(LaunchTruth, "sim/launch_truth", latched)
        # the launcher's hardware as it stands (the Tic holds its spring, the Maestro its pulses, with
        # or without the software): a launcher restarted on this world adopts it from here
        self.joints_pub = self.create_publisher(JointState, "sim/launcher_joints", latched)
        self._joints_sent: tuple[float, ...] | None = None
        self._joints_last: tuple[float, ...] | None = None
        self._joints_t = -math.inf
        self._JointState = JointState
        self.create_subscription(ActuatorEvent, "sim/actuator_events", self.on_event, 50)
        self.create_service(RayCast, "sim/ray_cast", self.on_ray_cast)
        self._msgs = (Clock, PoseStamped, TwistStamped, String, Imu, Range, ImuSamples, LaunchTruth)
        self._launch_stage: tuple[int, bool, bool] | None = None  # last published (count, ignited, landed)
        self._publish_joints()  # at once: a launcher starting beside this world asks its state first
        self.timer = self.create_timer(1.0 / float(self.params["tick_hz"]), self.tick)

    # --- parameters ---------------------------------------------------------------------------------
    def _policy(self) -> EventPolicy:
        return EventPolicy(
            float(self.params["max_event_age_s"]),
            float(self.params["max_event_lead_s"]),
            float(self.params["max_ignition_replay_s"]),
        )

    def _before_set_parameters(self, params: list[Any]) -> list[Any]:
        """Count and log every set that will be refused (out of range, wrong type: rclpy's descriptor
        or declare()'s check refuses it after this, with the reason); the list passes unchanged."""
        specs = {s.name: s for s in PARAMS}
        for p in params:
            reason = validate(specs[p.name], p.value) if p.name in specs else None
            if reason:
                self._count_refused_set(reason)
        return params

    def _on_set_parameters(self, params: list[Any]) -> Any:
        """Refuse turning use_sim_time on: this node is the clock."""
        from rcl_interfaces.msg import SetParametersResult

        for p in params:
            if p.name == "use_sim_time" and bool(p.value):
                reason = "sim_world publishes /clock itself: use_sim_time must stay false"
                self._count_refused_set(reason)
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _count_refused_set(self, reason: str) -> None:
        self.diagnostics.health.count("refused_parameter_sets")
        self.diagnostics.health.error("ParameterRangeError", reason, level=Level.WARN)
        self.get_logger().warning(f"refused parameter set: {reason}", throttle_duration_sec=1.0)

    def _after_set_parameters(self, params: list[Any]) -> None:
        names = {p.name for p in params}
        if "tick_hz" in names:
            self.destroy_timer(self.timer)
            self.timer = self.create_timer(1.0 / float(self.params["tick_hz"]), self.tick)
        if names & {"max_event_age_s", "max_event_lead_s", "max_ignition_replay_s"}:
            self.world.policy = self._policy()

    def _lag_s(self) -> float:
        """How far the integrated world runs behind /clock (sim s): physics_lag_ticks nominal ticks."""
        return (
            float(self.params["physics_lag_ticks"]) * float(self.params["time_scale"]) / float(self.params["tick_hz"])
        )

    # --- events -------------------------------------------------------------------------------------
    def now_s(self) -> float:
        """The present sim time: the last tick's, plus the wall time since it in realtime mode."""
        if self.params["clock_mode"] == "lockstep":
            return self.sim_time_s
        return self.sim_time_s + (time.monotonic() - self._last_wall) * float(self.params["time_scale"])

    def on_event(self, msg: Any) -> None:
        kind = EVENT_NAMES.get(int(msg.event))
        h = self.diagnostics.health
        if kind is None:
            h.count("unknown_events")
            self.get_logger().warning(f"unknown actuator event {msg.event}", throttle_duration_sec=5.0)
            return
        stamp = _seconds(msg.header.stamp)
        try:
            self.world.submit(kind, tuple(msg.value), stamp if stamp > 0.0 else None, self.now_s())
        except ActuatorEventError as exc:
            self._refused(kind, exc)
            return
        h.count("events")
        self._count_saturation()
        if self.world.replayed_ignitions > self._replayed_seen:
            self._replayed_seen = self.world.replayed_ignitions
            h.count("replayed_ignitions")
            h.set_value("ignition_replay_s", f"{self.world.max_ignition_replay_used_s:.6f}")

    _replayed_seen = 0

    def _count_saturation(self) -> None:
        """Wheel commands the world clipped at the servo limit since the last look: counted, warned."""
        n = self.world.saturated_wheel_commands - self._saturated_seen
        if n > 0:
            self._saturated_seen += n
            self.diagnostics.health.count("saturated_wheel_commands", n)
            self.get_logger().warning(
                f"wheel command saturated at the servo limit to {self.world.wheels}", throttle_duration_sec=5.0
            )

    def _refused(self, kind: str, exc: ActuatorEventError) -> None:
        h = self.diagnostics.health
        h.count("rejected_events")
        h.count(f"refused_{exc.reason}")
        # the sender's fault, not the world's: a warning, counted by exception name
        h.error(type(exc).__name__, f"rejected actuator event {kind}: {exc}", level=Level.WARN)
        self.get_logger().warning(f"rejected actuator event {kind}: {exc}", throttle_duration_sec=1.0)

    def on_ray_cast(self, request: Any, response: Any) -> Any:
        """Truth range along any ray; a zero direction is answered as no hit, never raised."""
        o = np.array([request.origin.x, request.origin.y, request.origin.z], dtype=float)
        d = np.array([request.direction.x, request.direction.y, request.direction.z], dtype=float)
        launch = request.frame_id == LAUNCH_FRAME
        if launch:  # the launch frame turns with the rover: same origin, rotated by its azimuth
            o, d = self.world.to_terrain(o), self.world.to_terrain(d)
        elif request.frame_id not in ("", TERRAIN_FRAME):
            self.diagnostics.health.count("rejected_ray_casts")
            response.hit, response.range_m = False, math.inf
            return response
        norm = float(np.linalg.norm(d))
        max_range = request.max_range_m if request.max_range_m > 0.0 else RAY_CAST_DEFAULT_MAX_M
        rng_m = self.world.cast(o, d / norm, max_range) if norm > 0.0 and np.all(np.isfinite(o)) else math.inf
        response.hit = math.isfinite(rng_m)
        response.range_m = float(rng_m)
        if response.hit:
            hit = o + d / norm * rng_m
            if launch:
                hit = self.world.to_launch(hit)
            response.point.x, response.point.y, response.point.z = (float(x) for x in hit)
        return response

    # --- the tick -----------------------------------------------------------------------------------
    def tick(self) -> None:
        """Advance sim time (clock_mode), integrate the world there applying due events at their
        stamps, publish /clock and the truth."""
        t0 = time.monotonic()
        scale = float(self.params["time_scale"])
        if self.params["clock_mode"] == "lockstep":
            target = self.sim_time_s + scale / float(self.params["tick_hz"])
        else:
            target = self.sim_time_s + (t0 - self._last_wall) * scale
        self._last_wall = t0
        lagged = target - self._lag_s()
        for ev in self.world.advance(max(lagged, self.world.t_s)):
            if ev.error is not None:
                self._refused(ev.kind, ev.error)
        self._count_saturation()
        self.sim_time_s = target
        self._publish()
        self._publish_joints()
        self.worst_tick_s = max(self.worst_tick_s, time.monotonic() - t0)

    def _publish_joints(self) -> None:
        """`sim/launcher_joints` (sensor_msgs/JointState, latched): preload (position: compression, m),
        wheel_0 and wheel_1 (velocity: the wheels' true speeds, rad/s, launcher sense), elevation
        (position, rad), rover_heading (position: the rover's azimuth, terrain frame, rad). At most
        every JOINTS_PERIOD_S while they move, and their resting values as soon as they settle: a
        late joiner (a restarted launcher) reads the last one."""
        w = self.world
        state = (float(w.compression_m), float(w.wheels[0]), float(w.wheels[1]), float(w.elevation_rad),
                 float(w.azimuth_rad))
        settled = state == self._joints_last
        self._joints_last = state
        if state == self._joints_sent:
            return
        if not settled and self.sim_time_s - self._joints_t < JOINTS_PERIOD_S:
            return
        self._joints_sent, self._joints_t = state, self.sim_time_s
        msg = self._JointState()
        msg.header.stamp = _stamp(self.sim_time_s)
        msg.header.frame_id = "launcher"
        msg.name = ["preload", "wheel_0", "wheel_1", "elevation", "rover_heading"]
        msg.position = [state[0], 0.0, 0.0, state[3], state[4]]
        msg.velocity = [0.0, state[1], state[2], 0.0, 0.0]
        self.joints_pub.publish(msg)

    def _publish(self) -> None:
        clock_t, pose_t, twist_t, string_t, imu_t, range_t, _s, _l = self._msgs
        c = clock_t()
        c.clock = _stamp(self.sim_time_s)
        self.clock_pub.publish(c)
        truth_stamp = _stamp(self.world.t_s)  # the integrated time: physics_lag_ticks behind /clock
        b = self.world.bot()
        ps = pose_t()
        ps.header.stamp = truth_stamp
        ps.header.frame_id = TERRAIN_FRAME
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = (float(x) for x in b.p)
        q = ps.pose.orientation
        q.w, q.x, q.y, q.z = (float(x) for x in b.q)
        self.pose_pub.publish(ps)
        tw = twist_t()
        tw.header = ps.header
        tw.twist.linear.x, tw.twist.linear.y, tw.twist.linear.z = (float(x) for x in b.v)
        tw.twist.angular.x, tw.twist.angular.y, tw.twist.angular.z = (float(x) for x in b.w_b)
        self.twist_pub.publish(tw)
        self.phase_pub.publish(string_t(data=b.phase))
        f, w = self.world.imu()
        im = imu_t()
        im.header.stamp = truth_stamp
        im.header.frame_id = "bot"
        im.linear_acceleration.x, im.linear_acceleration.y, im.linear_acceleration.z = (float(x) for x in f)
        im.angular_velocity.x, im.angular_velocity.y, im.angular_velocity.z = (float(x) for x in w)
        self.imu_pub.publish(im)
        r = range_t()
        r.header.stamp = truth_stamp
        r.header.frame_id = "rangefinder"
        r.radiation_type = range_t.INFRARED
        r.min_range, r.max_range = 0.2, 120.0
        r.field_of_view = math.radians(0.2)
        rng_m = self.world.range_truth()
        r.range = float(rng_m) if math.isfinite(rng_m) else math.inf
        self.range_pub.publish(r)
        self._publish_imu_samples()
        self._publish_launch_truth()

    def _publish_imu_samples(self) -> None:
        k, t, f, w = self.world.take_imu_samples()
        if k.size == 0:
            return
        m = self._msgs[6]()
        m.header.stamp = _stamp(float(t[0]))
        m.header.frame_id = "bot"
        m.first_index = int(k[0])
        m.period_s = 1.0 / self.world.imu_odr_hz
        m.t_s = t.tolist()
        m.ax, m.ay, m.az = f[:, 0].tolist(), f[:, 1].tolist(), f[:, 2].tolist()
        m.gx, m.gy, m.gz = w[:, 0].tolist(), w[:, 1].tolist(), w[:, 2].tolist()
        self.imu_samples_pub.publish(m)

    def _publish_launch_truth(self) -> None:
        """Latched launch truth: once the bot has left the tube, again at ignition and at touchdown."""
        rec = self.world.record
        now = self.world.t_s
        if rec is None or now < rec.separation_s:
            return
        ignited = rec.ignition_s is not None
        landed = rec.touchdown_s is not None
        stage = (rec.launch_count, ignited, landed)
        if stage == self._launch_stage:
            return
        self._launch_stage = stage
        m = self._msgs[7]()
        m.header.stamp = _stamp(rec.separation_s)
        m.header.frame_id = "launch"
        m.launch_count = rec.launch_count
        m.release_stamp = _stamp(rec.release_s)
        m.separation_stamp = m.header.stamp
        m.stroke_time_s = rec.separation_s - rec.release_s
        m.compression_m = rec.compression_m
        m.launch_angle_rad = rec.launch_angle_rad
        v = rec.exit_velocity_launch_mps
        m.exit_velocity_mps.x, m.exit_velocity_mps.y, m.exit_velocity_mps.z = (float(x) for x in v)
        m.exit_speed_mps = float(np.linalg.norm(v))
        m.body_rate_radps.x, m.body_rate_radps.y, m.body_rate_radps.z = (float(x) for x in rec.body_rate_radps)
        q = rec.exit_attitude_launch
        m.exit_attitude.w, m.exit_attitude.x, m.exit_attitude.y, m.exit_attitude.z = (float(x) for x in q)
        m.spring_efficiency = rec.spring_efficiency
        m.launch_azimuth_rad = float(rec.azimuth_rad)
        if rec.ignition_s is not None:
            m.ignited = True
            m.ignition_stamp = _stamp(rec.ignition_s)
            m.ignition_time_s = rec.ignition_s - rec.separation_s
            if rec.thrust_onset_s is not None:
                m.thrust_onset_time_s = rec.thrust_onset_s - rec.separation_s
                m.igniter_delay_s = rec.thrust_onset_s - rec.ignition_s
        m.motor_impulse_ns = float(rec.motor_impulse_ns)
        m.motor_burn_time_s = float(rec.motor_burn_time_s)
        if rec.touchdown_s is not None and rec.touchdown_p is not None and rec.touchdown_v is not None:
            m.landed = True
            m.touchdown_stamp = _stamp(rec.touchdown_s)
            tp, tv = rec.touchdown_p, rec.touchdown_v
            m.touchdown_position_m.x, m.touchdown_position_m.y, m.touchdown_position_m.z = (float(x) for x in tp)
            m.touchdown_velocity_mps.x, m.touchdown_velocity_mps.y, m.touchdown_velocity_mps.z = (float(x) for x in tv)
            m.touchdown_speed_mps = float(np.linalg.norm(tv))
        self.launch_truth_pub.publish(m)


def main(args: list[str] | None = None) -> int:
    from speer_common.node_main import run_node

    return run_node(SimWorldNode, args)
