"""The simulated world's ground truth during a mission (pure core behind sim_world_node).

Takes actuator events (elevation, preload, wheel speeds, loading attitude, release, ignition, reset)
and steps the truth forward in sim time: `submit` checks an event and queues it at its stamp,
`advance(t)` integrates to t and applies every queued event exactly at its stamp on the way (the
flight is stepped incrementally: dynamics/flight.FlightStepper, never re-flown from the start).
Truth is answered at the integrated time `t_s`: the bot's state, its true IMU at every sample time
k / imu_odr_hz passed on the way (`take_imu_samples`), the launch record, the rangefinder's ray.

Event timing (EventPolicy): release and ignition take effect at their stamps. A stamp that is not
finite or not > 0 is refused (unstamped), as is one behind the integrated state (the world never
rewinds), more than max_age_s behind `now` (stale), or more than max_lead_s ahead of it (far
future). Configuration events (elevation, preload, wheels, loading attitude, reset) set the
launcher's state and take effect when they arrive, at the integrated time, whatever their stamp
(senders stamp them with their own clock: the preload node with sim time a tick behind, or wall
time). An accepted event is applied at its stamp; one that turns out impossible when its time comes
(ignition before separation, a second release) is refused then, with its reason, and changes
nothing.

Phases: loaded (in the wheels: spinning at the wheels' rate with this bot's slips, drawn when it is
loaded), the stroke (latch open to separation, integrated whole when the latch opens: 5-20 ms
of CPU for ~25 ms of sim, bench/bench_sim_world.py), flying, landed. The loading attitude is the attitude at tube exit
(spin_transfer.py): in the wheels the bot spins from it, and at the latch the phase is re-based so
that it leaves the tube with it (the launcher times the latch to the spin; the jump is that phase).

Frames (spin_transfer.py): commands come in the launch frame (the loading attitude is the plan's,
x along the launcher's azimuth); truth is answered in the terrain frame (the scenario's: terrain,
target and ray casts), which is the launch frame rotated by Rz(azimuth). BotTruth p, v, q are
terrain-frame (q: body -> terrain), w_b body axes.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from speer_sim.dynamics.flight import FlightStepper
from speer_sim.dynamics.motor_draw import DrawnCurves, MotorDraws
from speer_sim.dynamics.rigid_body import BodyState, quat_conj, quat_exp, quat_mul, quat_rotate
from speer_sim.dynamics.spin_transfer import body_rates, elevation_turn, launch_to_terrain
from speer_sim.dynamics.spring_launch import launch, loss_scale_for
from speer_sim.sensors.imu_model import ImuTruth
from speer_sim.sensors.raycast import cast_one
from speer_sim.world import scenario
from speer_sim.world.atmosphere import AeroDraws
from speer_sim.world.truth import Truth

FloatArray = NDArray[np.float64]

# a wheel command above the servo's limit saturates up to this factor and is refused beyond it
WHEEL_SATURATION_FACTOR = 2.0
EVENTS = ("elevation", "preload", "wheels", "attitude", "release", "ignite", "reset", "azimuth")
TIMED_EVENTS = ("release", "ignite")  # need a stamp: they take effect at it


class ActuatorEventError(ValueError):
    """An actuator event the world refuses (non-finite or out-of-range value, a stamp it cannot
    apply, an event impossible at its time); nothing changes. `reason` is a short key for counting."""

    def __init__(self, message: str, reason: str = "bad_value") -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class EventPolicy:
    """Which stamps the world takes (sim seconds relative to `now`, the present sim time)."""

    max_age_s: float = 0.5  # behind now by more: stale, refused
    max_lead_s: float = 120.0  # ahead of now by more: far future, refused
    # an ignition stamped up to this far behind the integrated state is replayed from the coast
    # (0: refused as past, like every other event). Why: the bot decides from IMU samples the world
    # has already integrated, so its honest stamp (the sample it fired on + its own latency) is
    # always a tick or so behind; refusing it, or applying it late, would move the ignition by the
    # sim's pipeline instead of the bot's. The coast is replayed from a snapshot (gravity only);
    # IMU samples already sent after the stamp stay as sent (at most this long without the burn).
    max_ignition_replay_s: float = 0.0


def _finite(event: str, values: FloatArray | tuple[float, ...]) -> None:
    if not np.all(np.isfinite(np.asarray(values, dtype=float))):
        raise ActuatorEventError(f"{event}: non-finite value in {list(values)}")


@dataclass(order=True)
class _Queued:
    stamp_s: float
    seq: int
    kind: str = field(compare=False)
    values: tuple[float, ...] = field(compare=False)


@dataclass
class AppliedEvent:
    kind: str
    stamp_s: float  # the sim time it took effect (or was refused) at
    error: ActuatorEventError | None = None


@dataclass
class LaunchRecord:
    """Truth of one launch (sim_world's latched sim/launch_truth). Times are sim time; vectors in
    the launch frame unless named terrain."""

    launch_count: int
    release_s: float
    separation_s: float
    compression_m: float
    launch_angle_rad: float
    exit_velocity_launch_mps: FloatArray  # (3,)
    body_rate_radps: FloatArray  # (3,) body axes
    exit_attitude_launch: FloatArray  # (4,) body -> launch frame, scalar first
    spring_efficiency: float  # the stroke's own (spring_launch.py)
    azimuth_rad: float = 0.0  # the launch frame's x from the terrain frame's x at the release (the rover's heading)
    ignition_s: float | None = None  # sim time the igniter fired (the bot's command)
    thrust_onset_s: float | None = None  # sim time thrust began (the igniter's delay after it)
    motor_impulse_ns: float = math.nan  # this unit's total impulse as drawn and flown
    motor_burn_time_s: float = math.nan
    touchdown_s: float | None = None  # sim time of first terrain contact
    touchdown_p: FloatArray | None = None  # (3,) terrain frame
    touchdown_v: FloatArray | None = None  # (3,) terrain frame


@dataclass
class BotTruth:
    t_s: float
    phase: str  # loaded | flying | landed
    p: FloatArray
    v: FloatArray
    q: FloatArray  # scalar first, body -> terrain frame
    w_b: FloatArray


class SimWorld:
    def __init__(
        self,
        sc: scenario.Scenario,
        seed: int = 0,
        truth: Truth | None = None,
        noise: bool = True,
        *,
        imu_odr_hz: float = 1660.0,
        policy: EventPolicy | None = None,
        coast_step_s: float = 0.05,
        burn_step_s: float = 0.01,
    ) -> None:
        """truth: the real bot and launcher (default the scenario's, truth.py). noise: draw the
        scenario's spring-efficiency and wheel-slip noise per bot (False: the truth's rated spring
        and no slip, nothing drawn -- the noise-free world of Monte Carlo's Draws.none).
        coast_step_s, burn_step_s: the flight's RK4 steps, Monte Carlo's FlightConfig defaults (the
        coast is exact at any step under constant gravity; ticks and events cut steps shorter)."""
        self.sc = sc
        self.noise = bool(noise)
        self.truth = truth if truth is not None else sc.truth
        self.lp = self.truth.launcher
        self.rng = np.random.default_rng(seed)
        # the elevation servo's repeatability on a stream of its own: drawing it does not shift the
        # spring, slip, motor and air draws every scenario's recorded numbers were made with
        self._aim_rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0xA1])
        self.elevation_error_rad = 0.0  # the tube's true elevation minus the commanded one
        self.policy = policy or EventPolicy()
        self.imu_odr_hz = float(imu_odr_hz)
        self.steps = (coast_step_s, burn_step_s)
        self.saturated_wheel_commands = 0
        self.launch_count = 0
        self.azimuth_rad = sc.launcher_pose.azimuth_rad  # the rover's heading (the azimuth event turns it)
        self._range_truth = (math.nan, math.nan)  # (azimuth, range) of the last range_truth cast
        self.t_s = 0.0  # sim time of the integrated state
        self._queue: list[_Queued] = []
        self._seq = itertools.count()
        self._imu_k = 1  # next IMU sample index (t = k / odr), from the first sample after t = 0
        self._imu_out: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray]] = []
        self._applied_now: list[AppliedEvent] = []  # replayed ignitions, reported by the next advance
        self.replayed_ignitions = 0
        self.max_ignition_replay_used_s = 0.0
        self.reset()

    # --- the bot in the launcher ---------------------------------------------------------------
    def reset(self) -> None:
        """A new bot in the launcher (the launcher keeps its elevation, preload and wheels only at
        start): its stroke's loss scale and its wheel slips are drawn now (noise on)."""
        nz = self.sc.noise
        eta = self.lp.spring_efficiency
        if self.noise:
            eta *= 1.0 + self.rng.normal(0.0, nz.spring_efficiency_rel)
        # as Monte Carlo maps its draw (the rated efficiency: the calibration's own scale, ~1)
        self._loss_scale = float(loss_scale_for(eta, self.truth.spring()))
        self._slips = self.rng.normal(0.0, nz.wheel_slip_rel, 2) if self.noise else np.zeros(2)
        # this bot's motor and igniter (motor_draw.py); without noise the rated motor at the mean delay
        md = MotorDraws.draw(nz, 1, self.rng) if self.noise else MotorDraws.nominal(1, nz.igniter_delay_s)
        self.motor = DrawnCurves(self.sc.motor, md).curve(0)
        self.igniter_delay_s = float(md.igniter_delay_s[0])
        # its drag coefficient and the gusts it will fly through (only in air: lunar draws unchanged)
        air = self.sc.atmosphere
        self._aero = None if not air.present else self.sc.aero(
            AeroDraws.draw(nz.drag_cd_rel, air.wind, 1, self.rng, 600.0) if self.noise else AeroDraws.nominal(1),
            self.truth.bot.radius_m)
        if not hasattr(self, "elevation_rad"):
            self.elevation_rad = math.radians(45.0)
            self.compression_m = 0.0
            self.wheels = (0.0, 0.0)
        self.q_load = np.array([1.0, 0.0, 0.0, 0.0])  # the loader's attitude, launch frame
        self._spin_ref = (self.t_s, self._q_load_terrain())  # loaded: q(t) = q_ref exp(w (t - t_ref))
        self.release_t: float | None = None  # separation instant (flight t = 0), sim time
        self.latch_t: float | None = None  # latch opened, sim time
        self.ignite_t: float | None = None
        self.stroke_s = math.nan
        self._state0: BodyState | None = None
        self._stepper: FlightStepper | None = None
        self._coast_history: deque[tuple[float, FlightStepper]] = deque()  # (sim time, coast snapshot)
        self._imu: ImuTruth | None = None
        self.record: LaunchRecord | None = None

    # --- events ---------------------------------------------------------------------------------
    def submit(self, kind: str, values: tuple[float, ...], stamp_s: float | None, now_s: float) -> None:
        """Check an event and queue it at its stamp (release, ignition); a configuration event is
        applied at once, at the integrated time t_s, whatever its stamp. Raises ActuatorEventError
        with a reason; then nothing changes."""
        if kind not in EVENTS:
            raise ActuatorEventError(f"unknown event {kind!r}", "unknown_event")
        vals = tuple(float(v) for v in values)
        self._check_values(kind, vals)
        if kind not in TIMED_EVENTS:
            self._apply(kind, vals)  # the launcher's state, at the integrated time: its stamp is not used
            return
        stamp = math.nan if stamp_s is None else float(stamp_s)
        if not math.isfinite(stamp) or stamp <= 0.0:
            raise ActuatorEventError(f"{kind}: stamp {stamp_s} is not a sim time (> 0 s): unstamped", "unstamped")
        if kind == "ignite" and self.t_s - self.policy.max_ignition_replay_s <= stamp < self.t_s:
            self._ignite_replayed(stamp)
            self._applied_now.append(AppliedEvent(kind, stamp))
            return
        if stamp < self.t_s:
            raise ActuatorEventError(
                f"{kind}: stamp {stamp:.6f} s is behind the world's state at {self.t_s:.6f} s (no rewind)", "past"
            )
        if stamp < now_s - self.policy.max_age_s:
            raise ActuatorEventError(
                f"{kind}: stamp {stamp:.6f} s is more than {self.policy.max_age_s} s behind now {now_s:.6f} s", "stale"
            )
        if stamp > now_s + self.policy.max_lead_s:
            raise ActuatorEventError(
                f"{kind}: stamp {stamp:.6f} s is more than {self.policy.max_lead_s} s ahead of now {now_s:.6f} s",
                "far_future",
            )
        heapq.heappush(self._queue, _Queued(stamp, next(self._seq), kind, vals))

    def pending(self) -> int:
        return len(self._queue)

    def advance(self, t_target: float) -> list[AppliedEvent]:
        """Integrate to sim time t_target, applying each queued event at its stamp on the way."""
        if not math.isfinite(t_target) or t_target < self.t_s:
            raise ValueError(f"advance to {t_target} s: behind the world's state at {self.t_s} s")
        done, self._applied_now = self._applied_now, []
        while self._queue and self._queue[0].stamp_s <= t_target:
            ev = heapq.heappop(self._queue)
            self._integrate_to(ev.stamp_s)
            try:
                self._apply(ev.kind, ev.values)
                done.append(AppliedEvent(ev.kind, ev.stamp_s))
            except ActuatorEventError as exc:
                done.append(AppliedEvent(ev.kind, ev.stamp_s, exc))
        self._integrate_to(t_target)
        return done

    def _check_values(self, kind: str, v: tuple[float, ...]) -> None:
        need = {"elevation": 1, "preload": 1, "wheels": 2, "attitude": 4, "azimuth": 1}.get(kind, 0)
        if len(v) < need:
            raise ActuatorEventError(f"{kind}: needs {need} value(s), got {len(v)}", "missing_value")
        if need:
            _finite(kind, v[:need])
        if kind == "elevation":
            lo, hi = self.lp.min_launch_angle_rad, self.lp.max_launch_angle_rad
            if not lo <= v[0] <= hi:
                raise ActuatorEventError(f"elevation {v[0]} rad outside the launcher's range [{lo}, {hi}]")
        elif kind == "preload" and not 0.0 <= v[0] <= self.lp.max_compression_m:
            raise ActuatorEventError(f"preload {v[0]} m outside [0, {self.lp.max_compression_m}]")
        elif kind == "wheels":
            w_max = self.lp.wheel_max_speed_radps
            if max(abs(v[0]), abs(v[1])) > WHEEL_SATURATION_FACTOR * w_max:
                raise ActuatorEventError(
                    f"wheels ({v[0]}, {v[1]}) rad/s beyond {WHEEL_SATURATION_FACTOR:g} x the servo limit {w_max} rad/s"
                )
        elif kind == "attitude" and float(np.linalg.norm(v[:4])) < 1e-9:
            raise ActuatorEventError("attitude: zero quaternion")
        elif kind == "azimuth" and self.release_t is not None:
            raise ActuatorEventError("azimuth: the rover does not turn with a bot released (reset first)", "released")

    def _apply(self, kind: str, v: tuple[float, ...]) -> None:
        if kind == "elevation":
            # the servo lands within its repeatability of where it is sent, off by its horn's offset
            # (the truth's aim section); the bot held in the tube turns with it
            err = self.truth.elevation_offset_rad
            if self.noise:
                err += float(self._aim_rng.normal(0.0, math.radians(self.sc.noise.launch_angle_deg)))
            self._tilt(err)
            self.elevation_rad = v[0] + err
        elif kind == "preload":
            self.compression_m = v[0]
        elif kind == "wheels":
            self._set_wheels(v[0], v[1])
        elif kind == "attitude":
            q = np.array([v[3], v[0], v[1], v[2]])
            self.q_load = q / np.linalg.norm(q)
            self._spin_ref = (self.t_s, self._q_load_terrain())
        elif kind == "release":
            self._release()
        elif kind == "ignite":
            self._ignite()
        elif kind == "reset":
            self.reset()
        elif kind == "azimuth":  # the rover turns: the launch plane of the next release
            self.azimuth_rad = math.remainder(v[0], 2 * math.pi)
            self._spin_ref = (self.t_s, self._q_load_terrain())

    # immediate forms (tests, Monte Carlo-like scripts): applied at the integrated time
    def set_elevation(self, rad: float) -> None:
        self._now("elevation", (rad,))

    def set_preload(self, m: float) -> None:
        self._now("preload", (m,))

    def set_wheels(self, w0: float, w1: float) -> bool:
        """Wheel servo speeds (rad/s). The servos saturate at the truth's wheel_max_speed_radps: a
        command up to WHEEL_SATURATION_FACTOR times that is clipped to it (returns True, counted in
        saturated_wheel_commands); beyond, it is nonsense, not a servo limit, and is refused."""
        before = self.saturated_wheel_commands
        self._now("wheels", (w0, w1))
        return self.saturated_wheel_commands > before

    def set_azimuth(self, rad: float) -> None:
        """The rover turns the launcher to `rad` (terrain frame, left of its x > 0); refused with a
        bot released."""
        self._now("azimuth", (rad,))

    def load_attitude(self, q_wxyz: FloatArray) -> None:
        q = np.asarray(q_wxyz, dtype=float)
        self._now("attitude", (q[1], q[2], q[3], q[0]))

    def release(self, t_s: float) -> None:
        """Latch opens at sim time t_s (integrating there first)."""
        self._at("release", t_s)

    def ignite(self, t_s: float) -> None:
        """Igniter fires at sim time t_s (integrating there first)."""
        self._at("ignite", t_s)

    def _now(self, kind: str, v: tuple[float, ...]) -> None:
        self._check_values(kind, tuple(float(x) for x in v))
        self._apply(kind, tuple(float(x) for x in v))

    def _at(self, kind: str, t_s: float) -> None:
        if not math.isfinite(t_s) or t_s < self.t_s:
            raise ActuatorEventError(f"{kind} at {t_s} s: behind the world's state at {self.t_s} s", "past")
        self._integrate_to(t_s)
        self._apply(kind, ())

    def _set_wheels(self, w0: float, w1: float) -> None:
        w_max = self.lp.wheel_max_speed_radps
        clipped = (float(np.clip(w0, -w_max, w_max)), float(np.clip(w1, -w_max, w_max)))
        self.saturated_wheel_commands += int(clipped != (float(w0), float(w1)))
        if self.latch_t is None:  # in the wheels: keep the attitude continuous, change the rate
            self._spin_ref = (self.t_s, self._loaded_attitude(self.t_s))
        self.wheels = clipped

    def _release(self) -> None:
        if self.latch_t is not None:
            raise ActuatorEventError("release: the latch is already open (EVENT_RESET loads a new bot)", "released")
        t_now = self.t_s
        st = launch(
            self.truth.spring(),
            self.compression_m,
            self.elevation_rad,
            self.truth.bot.mass_kg,
            self.sc.gravity_mps2,
            loss_scale=self._loss_scale,
            record_pulse=True,
        )
        w_b = self._wheel_body_rate()
        th, az = self.elevation_rad, self.azimuth_rad
        v0 = float(st.speed_mps[0])
        self.stroke_s = float(st.stroke_time_s[0])
        self.latch_t = t_now
        self.release_t = t_now + self.stroke_s  # separation instant (flight t = 0)
        q0 = self._q_load_terrain()
        v = v0 * np.array([math.cos(th) * math.cos(az), math.cos(th) * math.sin(az), math.sin(th)])
        self._state0 = BodyState(
            np.zeros((1, 3)), v[None, :], q0[None, :], w_b[None, :], np.full(1, self.truth.bot.mass_kg)
        )
        self._stepper = FlightStepper(
            self._state0,
            self.motor,
            self.sc.gravity_mps2,
            self.sc.terrain(),
            bot_radius_m=self.truth.bot.radius_m,
            coast_step_s=self.steps[0],
            burn_step_s=self.steps[1],
            aero=self._aero,
        )
        self._imu = ImuTruth(
            q0,
            w_b,
            th,
            st.pulse_t_s,
            st.pulse_accel_mps2[0],
            self.stroke_s,
            None,
            0.0,
            self.truth.bot.mass_kg,
            math.inf,
            self.sc.gravity_mps2,
            np.zeros(3),
            az,
        )
        self.launch_count += 1
        self.record = LaunchRecord(
            self.launch_count,
            t_now,
            self.release_t,
            self.compression_m,
            th,
            v0 * np.array([math.cos(th), 0.0, math.sin(th)]),
            w_b.copy(),
            self._q_load_launch(),
            float(st.efficiency[0]),
            float(self.azimuth_rad),
            motor_impulse_ns=self.motor.total_impulse_ns,
            motor_burn_time_s=self.motor.burn_time_s,
        )

    def _ignite_replayed(self, stamp: float) -> None:
        """Igniter fired at `stamp`, behind the integrated state: thrust starts the igniter's delay
        later; if that is behind the state too, replay the coast from the latest snapshot at or
        before it, ignite exactly there, integrate back to t_s."""
        if self._stepper is None or self.release_t is None:
            raise ActuatorEventError("ignite: the bot is still in the launcher (no release)", "not_launched")
        if stamp < self.release_t:
            raise ActuatorEventError(
                f"ignite: at {stamp:.6f} s the bot is still in the tube (separation at {self.release_t:.6f} s)",
                "in_tube",
            )
        onset = stamp + self.igniter_delay_s
        if onset - self.release_t >= self._stepper.t:  # thrust still ahead: no replay needed
            self._ignite(stamp)
            return
        base = None
        for t_w, snap in reversed(self._coast_history):
            if t_w <= onset:
                base = snap
                break
        if base is None or self._stepper.ignition_s is not None or self._stepper.touched:
            raise ActuatorEventError(
                f"ignite: stamp {stamp:.6f} s is behind the world's state at {self.t_s:.6f} s and no coast "
                "snapshot covers it (no rewind)",
                "past",
            )
        st = base.snapshot()
        try:
            st.advance_to(onset - self.release_t)
            st.ignite(onset - self.release_t)
        except ValueError as exc:
            raise ActuatorEventError(f"ignite: {exc}", "ignition_refused") from exc
        was_touched = self._stepper.touched
        st.advance_to(self.t_s - self.release_t)
        self._stepper = st
        self._coast_history.clear()
        self.replayed_ignitions += 1
        self.max_ignition_replay_used_s = max(self.max_ignition_replay_used_s, self.t_s - stamp)
        self.ignite_t = stamp
        assert self._imu is not None and self.record is not None
        self._imu.curve = self.motor
        self._imu.ignition_s = st.ignition_s or 0.0
        self.record.ignition_s = stamp
        self.record.thrust_onset_s = onset
        if st.touched and not was_touched:
            self._imu.touchdown_s = st.touchdown_s
            self.record.touchdown_s = self.release_t + st.touchdown_s
            self.record.touchdown_p = st.s.p[0].copy()
            self.record.touchdown_v = st.s.v[0].copy()

    def _ignite(self, stamp: float | None = None) -> None:
        """The igniter fires at stamp (default now); thrust starts its delay later."""
        fire = self.t_s if stamp is None else stamp
        if self._stepper is None or self.release_t is None:
            raise ActuatorEventError("ignite: the bot is still in the launcher (no release)", "not_launched")
        if fire < self.release_t:
            raise ActuatorEventError(
                f"ignite: at {fire:.6f} s the bot is still in the tube (separation at {self.release_t:.6f} s)",
                "in_tube",
            )
        onset = fire + self.igniter_delay_s
        try:
            self._stepper.ignite(onset - self.release_t)
        except ValueError as exc:
            raise ActuatorEventError(f"ignite: {exc}", "ignition_refused") from exc
        self.ignite_t = fire
        assert self._imu is not None and self.record is not None
        self._imu.curve = self.motor
        self._imu.ignition_s = self._stepper.ignition_s or 0.0
        self.record.ignition_s = fire
        self.record.thrust_onset_s = onset

    # --- integration ------------------------------------------------------------------------------
    def _integrate_to(self, t: float) -> None:
        if t <= self.t_s:
            return
        if self._stepper is not None and self.release_t is not None and t > self.release_t:
            st = self._stepper
            replay = self.policy.max_ignition_replay_s
            if replay > 0.0 and st.ignition_s is None and not st.touched:
                hist = self._coast_history
                hist.append((self.t_s, st.snapshot()))
                while len(hist) > 1 and hist[1][0] <= t - replay:
                    hist.popleft()
            was_touched = st.touched
            st.advance_to(t - self.release_t)
            if st.touched and not was_touched:
                assert self._imu is not None and self.record is not None
                self._imu.touchdown_s = st.touchdown_s
                self.record.touchdown_s = self.release_t + st.touchdown_s
                self.record.touchdown_p = st.s.p[0].copy()
                self.record.touchdown_v = st.s.v[0].copy()
        self._sample_imu(self.t_s, t)
        self.t_s = t

    def _sample_imu(self, t0: float, t1: float) -> None:
        """True IMU at every sample time k / odr in (t0, t1] (no event inside the interval)."""
        odr = self.imu_odr_hz
        k_end = math.floor(t1 * odr + 1e-9)
        if k_end < self._imu_k:
            return
        k = np.arange(self._imu_k, k_end + 1)
        t = k / odr
        self._imu_k = int(k_end) + 1
        f, w = self.imu_samples(t)
        self._imu_out.append((k.astype(float), t, f, w))

    def take_imu_samples(self) -> tuple[NDArray[np.int64], FloatArray, FloatArray, FloatArray]:
        """Every IMU sample integrated since the last call: (k, t (N,), f (N, 3), w (N, 3))."""
        if not self._imu_out:
            return np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
        k, t, f, w = (np.concatenate([x[i] for x in self._imu_out]) for i in range(4))
        self._imu_out.clear()
        return k.astype(np.int64), t, f, w

    # --- truth at the integrated time -------------------------------------------------------------
    def _wheel_body_rate(self) -> FloatArray:
        """Body rate (3,) the wheels give the bot now, with this bot's slips."""
        r_bot, r_wheel = self.truth.bot.radius_m, self.lp.wheel_radius_m
        return body_rates(self.wheels[0], self.wheels[1], self._slips[0], self._slips[1], r_bot, r_wheel)[0]

    def _q_load_launch(self) -> FloatArray:
        """The loading attitude (a launch-frame command, given relative to the tube at its commanded
        elevation) turned with the tube by its elevation error: the bot's true attitude in the tube."""
        return quat_mul(elevation_turn(self.elevation_error_rad)[None, :], self.q_load[None, :])[0]

    def _q_load_terrain(self) -> FloatArray:
        """The loading attitude in the terrain frame (_q_load_launch at the rover's azimuth)."""
        return quat_mul(launch_to_terrain(self.azimuth_rad)[None, :], self._q_load_launch()[None, :])[0]

    def _tilt(self, err_rad: float) -> None:
        """The tube's elevation error becomes err_rad: a bot in the wheels turns with the tube (its
        attitude continuous, turned by the change about the launch frame's y axis)."""
        d = err_rad - self.elevation_error_rad
        self.elevation_error_rad = err_rad
        if d == 0.0 or self.latch_t is not None:
            return
        l2t = launch_to_terrain(self.azimuth_rad)
        turn = quat_mul(quat_mul(l2t[None, :], elevation_turn(d)[None, :]), quat_conj(l2t[None, :]))
        self._spin_ref = (self.t_s, quat_mul(turn, self._loaded_attitude(self.t_s))[0])

    def _loaded_attitude(self, t: FloatArray | float) -> FloatArray:
        t_ref, q_ref = self._spin_ref
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        w = self._wheel_body_rate()
        return quat_mul(np.broadcast_to(q_ref, (tt.size, 4)), quat_exp(w[None, :] * (tt - t_ref)[:, None]))

    def bot(self) -> BotTruth:
        """The bot at the integrated time t_s."""
        t = self.t_s
        if self.release_t is None or self._stepper is None or self._state0 is None:
            return BotTruth(t, "loaded", np.zeros(3), np.zeros(3), self._loaded_attitude(t)[0], self._wheel_body_rate())
        s0 = self._state0
        if t < self.release_t:  # in the stroke: spinning up to the exit attitude
            q = quat_mul(s0.q, quat_exp(s0.w_b * (t - self.release_t)))[0]
            return BotTruth(t, "loaded", np.zeros(3), np.zeros(3), q, s0.w_b[0].copy())
        st = self._stepper
        if st.touched:
            return BotTruth(t, "landed", st.s.p[0].copy(), np.zeros(3), st.s.q[0].copy(), np.zeros(3))
        return BotTruth(t, "flying", st.s.p[0].copy(), st.s.v[0].copy(), st.s.q[0].copy(), s0.w_b[0].copy())

    def imu(self) -> tuple[FloatArray, FloatArray]:
        """True specific force and body rate (3,) at the integrated time."""
        f, w = self.imu_samples(np.array([self.t_s]))
        return f[0], w[0]

    def imu_samples(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """True specific force and body rate (N, 3), body axes, at sim times t (N,) not ahead of the
        integrated state (and, in the wheels, not before the last wheel or attitude change)."""
        t = np.asarray(t, dtype=float)
        if self._imu is None or self.release_t is None:
            q = self._loaded_attitude(t)
            up = np.broadcast_to(np.array([0.0, 0.0, self.sc.gravity_mps2]), (t.size, 3))
            return quat_rotate(quat_conj(q), up), np.tile(self._wheel_body_rate(), (t.size, 1))
        return self._imu.sample(t - self.release_t)

    def cast(self, origin: FloatArray, direction: FloatArray, max_range_m: float) -> float:
        """Range along a unit ray to the terrain (inf when nothing is hit within max_range_m)."""
        return cast_one(self.sc.terrain(), origin, direction, max_range_m)

    def to_terrain(self, v: FloatArray) -> FloatArray:
        """A launch-frame vector (or point: same origin) in the terrain frame at the rover's azimuth."""
        c, s = math.cos(self.azimuth_rad), math.sin(self.azimuth_rad)
        x, y, z = (float(a) for a in v)
        return np.array([c * x - s * y, s * x + c * y, z])

    def to_launch(self, v: FloatArray) -> FloatArray:
        c, s = math.cos(self.azimuth_rad), math.sin(self.azimuth_rad)
        x, y, z = (float(a) for a in v)
        return np.array([c * x + s * y, -s * x + c * y, z])

    def range_truth(self) -> float:
        """Range along the sensor head's rangefinder beam at its survey pointing (config/sensor_head.yaml);
        the beam only moves with the rover, so the cast is kept per azimuth (the world ticks fast)."""
        if self._range_truth[0] != self.azimuth_rad:
            head = self.sc.sensor_head
            o = self.to_terrain(head.rangefinder_origin())
            r = cast_one(self.sc.terrain(), o, self.to_terrain(head.rangefinder_direction()))
            self._range_truth = (self.azimuth_rad, r)
        return self._range_truth[1]
