"""sim_world: owns ground truth during a simulated mission and publishes /clock.

Subscribes `sim/actuator_events` (speer_msgs/ActuatorEvent). Publishes `/clock`
(rosgraph_msgs/Clock, sim time advancing `time_scale` x faster than wall time), `sim/bot_pose`
(geometry_msgs/PoseStamped, frame "terrain"), `sim/bot_twist` (geometry_msgs/TwistStamped: linear in the
terrain frame, angular in body axes), `sim/bot_phase` (std_msgs/String: loaded, flying, landed),
`sim/imu_truth` (sensor_msgs/Imu, body frame, no noise, the state at the tick),
`sim/imu_samples` (speer_msgs/ImuSamples: every true IMU sample t = k / imu_odr_hz of the tick,
body frame "bot", noise-free, for the bot's sim IMU backend, which adds the LSM6DSOX model of
speer_sim/sensors/imu_model.py; in the wheels, in the stroke, in flight and landed),
`sim/launch_truth` (speer_msgs/LaunchTruth, latched (transient local, depth 1): release and
separation stamps, exit velocity in the launch frame, body rate at separation; re-published with the
ignition and with the touchdown filled in) and
`sim/range_truth` (sensor_msgs/Range along the launcher boresight). Serves `sim/ray_cast`
(speer_msgs/RayCast: any ray into the terrain, for sensor backends). Sim backends add their own noise.
Frames: "terrain" is the scenario's frame (origin at the tube exit, z up; terrain, target and ray
casts), the launch frame of the plan rotated by the launcher's azimuth about z. The loading attitude
event is a launch-frame command, as the plan gives it (world.py, spin_transfer.py).
Rejected actuator events (non-finite or impossible values, missing values, an elevation outside the
launcher's range, wheel speeds beyond twice the servo limit) change nothing; they are logged
(throttled) and counted by exception name on /diagnostics. Wheel speeds between the servo limit and
twice it saturate at the limit (counted as saturated_wheel_commands, warning logged).
Parameter `noise` (read-only, default true): false releases the bot with the truth's exact spring
efficiency and no wheel slip (world.py), the noise-free world Monte Carlo flies with Draws.none.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from rclpy.node import Node

from speer_common.diagnostics import DiagnosticsPublisher
from speer_common.errors import StartupError
from speer_common.health import Level
from speer_common.params import ParamSpec, declare
from speer_sim.world import scenario
from speer_sim.world.world import SimWorld

RAY_CAST_DEFAULT_MAX_M = 500.0
TERRAIN_FRAME = "terrain"  # the world's truth frame (see the module docstring)

PARAMS = (
    ParamSpec("scenario", "test_pit_40m", "scenario name in config/scenarios or a YAML path", read_only=True),
    ParamSpec("seed", 0, "random seed of the world's noise draws", min_value=0, max_value=2**31 - 1, read_only=True),
    ParamSpec(
        "noise",
        True,
        "draw the scenario's spring-efficiency and wheel-slip noise at release (false: noise-free truth)",
        read_only=True,
    ),
    ParamSpec("tick_hz", 100.0, "sim steps per wall second (Hz)", min_value=1.0, max_value=2000.0),
    ParamSpec("time_scale", 1.0, "sim seconds per wall second", min_value=0.01, max_value=100.0),
    ParamSpec(
        "imu_odr_hz", 1660.0, "sample rate of sim/imu_samples (Hz)", min_value=12.5, max_value=6660.0, read_only=True
    ),
)


class SimWorldNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("sim_world", **kwargs)
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, Range
        from speer_msgs.msg import ActuatorEvent, ImuSamples, LaunchTruth
        from speer_msgs.srv import RayCast
        from std_msgs.msg import String

        self.params = declare(self, PARAMS)
        try:
            sc = scenario.load(str(self.params["scenario"]))
        except scenario.ScenarioError as exc:
            raise StartupError(str(exc)) from exc
        self.world = SimWorld(sc, int(self.params["seed"]), noise=bool(self.params["noise"]))
        self.diagnostics = DiagnosticsPublisher(self, "world", "sim_world")
        self.diagnostics.health.ok(f"scenario {sc.name}")
        self.sim_time_s = 0.0
        self._Event = ActuatorEvent
        self.clock_pub = self.create_publisher(Clock, "/clock", 10)
        self.pose_pub = self.create_publisher(PoseStamped, "sim/bot_pose", 10)
        self.twist_pub = self.create_publisher(TwistStamped, "sim/bot_twist", 10)
        self.phase_pub = self.create_publisher(String, "sim/bot_phase", 10)
        self.imu_pub = self.create_publisher(Imu, "sim/imu_truth", 10)
        self.range_pub = self.create_publisher(Range, "sim/range_truth", 10)
        self.imu_samples_pub = self.create_publisher(ImuSamples, "sim/imu_samples", 50)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.launch_truth_pub = self.create_publisher(LaunchTruth, "sim/launch_truth", latched)
        self._ImuSamples, self._LaunchTruth = ImuSamples, LaunchTruth
        self._imu_k = 0  # next IMU sample index to publish (t = k / imu_odr_hz)
        self._launch_stage: tuple[int, bool, bool, bool] | None = None  # last published (count, sep, ign, land)
        self.create_subscription(ActuatorEvent, "sim/actuator_events", self.on_event, 10)
        self.create_service(RayCast, "sim/ray_cast", self.on_ray_cast)
        self._msgs = (Clock, PoseStamped, TwistStamped, String, Imu, Range)
        self.timer = self.create_timer(1.0 / float(self.params["tick_hz"]), self.tick)

    def on_event(self, msg: Any) -> None:
        e, v, t = self._Event, list(msg.value), self.sim_time_s
        try:
            if msg.event == e.EVENT_SET_ELEVATION:
                self.world.set_elevation(v[0])
            elif msg.event == e.EVENT_SET_PRELOAD:
                self.world.set_preload(v[0])
            elif msg.event == e.EVENT_SET_WHEELS:
                if self.world.set_wheels(v[0], v[1]):
                    self.diagnostics.health.count("saturated_wheel_commands")
                    self.get_logger().warning(
                        f"wheel command {v[:2]} rad/s saturated at the servo limit to {self.world.wheels}",
                        throttle_duration_sec=5.0,
                    )
            elif msg.event == e.EVENT_LOAD_ATTITUDE:
                self.world.load_attitude(np.array([v[3], v[0], v[1], v[2]]))
            elif msg.event == e.EVENT_RELEASE:
                self.world.release(t)
            elif msg.event == e.EVENT_IGNITE:
                self.world.ignite(t)
            elif msg.event == e.EVENT_RESET:
                self.world.reset()
            else:
                self.diagnostics.health.count("unknown_events")
                self.get_logger().warning(f"unknown actuator event {msg.event}", throttle_duration_sec=5.0)
                return
            self.diagnostics.health.count("events")
        except (IndexError, ValueError) as exc:  # ActuatorEventError is a ValueError
            self.diagnostics.health.count("rejected_events")
            # the sender's fault, not the world's: a warning, counted by exception name
            self.diagnostics.health.error(
                type(exc).__name__, f"rejected actuator event {msg.event}: {exc}", level=Level.WARN
            )
            self.get_logger().warning(f"rejected actuator event {msg.event}: {exc}", throttle_duration_sec=1.0)

    def on_ray_cast(self, request: Any, response: Any) -> Any:
        """Truth range along any ray; a zero direction is answered as no hit, never raised."""
        o = np.array([request.origin.x, request.origin.y, request.origin.z], dtype=float)
        d = np.array([request.direction.x, request.direction.y, request.direction.z], dtype=float)
        norm = float(np.linalg.norm(d))
        max_range = request.max_range_m if request.max_range_m > 0.0 else RAY_CAST_DEFAULT_MAX_M
        rng_m = self.world.cast(o, d / norm, max_range) if norm > 0.0 and np.all(np.isfinite(o)) else math.inf
        response.hit = math.isfinite(rng_m)
        response.range_m = float(rng_m)
        if response.hit:
            hit = o + d / norm * rng_m
            response.point.x, response.point.y, response.point.z = (float(x) for x in hit)
        return response

    def tick(self) -> None:
        clock_t, pose_t, twist_t, string_t, imu_t, range_t = self._msgs
        self.sim_time_s += float(self.params["time_scale"]) / float(self.params["tick_hz"])
        sec = int(self.sim_time_s)
        stamp_ns = round((self.sim_time_s - sec) * 1e9)
        c = clock_t()
        c.clock.sec, c.clock.nanosec = sec, min(stamp_ns, 999_999_999)
        self.clock_pub.publish(c)
        b = self.world.bot(self.sim_time_s)
        ps = pose_t()
        ps.header.stamp = c.clock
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
        f, w = self.world.imu(self.sim_time_s)
        im = imu_t()
        im.header.stamp = c.clock
        im.header.frame_id = "bot"
        im.linear_acceleration.x, im.linear_acceleration.y, im.linear_acceleration.z = (float(x) for x in f)
        im.angular_velocity.x, im.angular_velocity.y, im.angular_velocity.z = (float(x) for x in w)
        self.imu_pub.publish(im)
        r = range_t()
        r.header.stamp = c.clock
        r.header.frame_id = "rangefinder"
        r.radiation_type = range_t.INFRARED
        r.min_range, r.max_range = 0.2, 120.0
        r.field_of_view = math.radians(0.2)
        rng_m = self.world.range_truth()
        r.range = float(rng_m) if math.isfinite(rng_m) else math.inf
        self.range_pub.publish(r)
        self._publish_imu_samples(c.clock)
        self._publish_launch_truth()

    def _publish_imu_samples(self, stamp: Any) -> None:
        """Every IMU sample time k / ODR up to the present sim time, in one message."""
        odr = float(self.params["imu_odr_hz"])
        k_end = math.floor(self.sim_time_s * odr + 1e-9)
        if k_end < self._imu_k:
            return
        k = np.arange(self._imu_k, k_end + 1)
        t = k / odr
        f, w = self.world.imu_samples(t)
        m = self._ImuSamples()
        m.header.stamp = _stamp(float(t[0]))
        m.header.frame_id = "bot"
        m.first_index = int(k[0])
        m.period_s = 1.0 / odr
        m.t_s = t.tolist()
        m.ax, m.ay, m.az = f[:, 0].tolist(), f[:, 1].tolist(), f[:, 2].tolist()
        m.gx, m.gy, m.gz = w[:, 0].tolist(), w[:, 1].tolist(), w[:, 2].tolist()
        self.imu_samples_pub.publish(m)
        self._imu_k = int(k_end) + 1

    def _publish_launch_truth(self) -> None:
        """Latched launch truth: once the bot has left the tube, again at ignition and at touchdown."""
        rec = self.world.record
        now = self.sim_time_s
        if rec is None or now < rec.separation_s:
            return
        ignited = rec.ignition_s is not None and now >= rec.ignition_s
        landed = rec.touchdown_s is not None and now >= rec.touchdown_s
        stage = (rec.launch_count, True, ignited, landed)
        if stage == self._launch_stage:
            return
        self._launch_stage = stage
        m = self._LaunchTruth()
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
        if ignited and rec.ignition_s is not None:
            m.ignited = True
            m.ignition_stamp = _stamp(rec.ignition_s)
            m.ignition_time_s = rec.ignition_s - rec.separation_s
        if landed and rec.touchdown_s is not None and rec.touchdown_p is not None and rec.touchdown_v is not None:
            m.landed = True
            m.touchdown_stamp = _stamp(rec.touchdown_s)
            m.touchdown_position_m.x, m.touchdown_position_m.y, m.touchdown_position_m.z = (
                float(x) for x in rec.touchdown_p
            )
            tv = rec.touchdown_v
            m.touchdown_velocity_mps.x, m.touchdown_velocity_mps.y, m.touchdown_velocity_mps.z = (float(x) for x in tv)
            m.touchdown_speed_mps = float(np.linalg.norm(tv))
        self.launch_truth_pub.publish(m)


def _stamp(t_s: float) -> Any:
    """builtin_interfaces/Time of a sim time (s), rounded to the nanosecond."""
    from builtin_interfaces.msg import Time

    ns = round(t_s * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def main(args: list[str] | None = None) -> int:
    from speer_common.node_main import run_node

    return run_node(SimWorldNode, args)
