"""bot_node end to end on its sim backends: the world's true IMU samples in (as sim/imu_samples
carries them), the real link (BotLink over loopback UDP, the launcher's GroundLink on the other
end signing the commands), the ignition out as a stamped EVENT_IGNITE on /sim/actuator_events.

The node's timer callbacks are called directly (STYLE.md: F Prime testers call their schedIn),
so the test, not the machine's load, sets the pace; the ROS wiring is checked by a subscriber.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from speer_bot.flight.states import State
from speer_bot.link import BotLink, BotLinkConfig, provision
from speer_bot.nodes.bot_node import BotNode
from speer_common.ignition_plan import IgnitionPlan, from_solution
from speer_common.link import auth, commands
from speer_common.link.packets import RateSample, StateReport
from speer_launcher.link.ground import GroundEvents, GroundLink, GroundLinkConfig
from speer_sim.campaign import imu_log
from speer_sim.campaign import montecarlo as mc
from speer_sim.world import scenario

KEY = auth.bot_key(auth.load_key("keys/sim_test_link.key"), 1)  # the node's default bot_id
ODR = 1660.0
RELEASE_S = 1.0
SPIN_S = 0.6
EMULATED_BUS: list[Any] = []  # the register-level fake the emulated_i2c backend opens


@pytest.fixture(scope="module")
def flight() -> tuple[Any, IgnitionPlan, Any]:
    """The world's true samples of one unignited flight (what sim/imu_samples carries), its plan."""
    sc = scenario.load("test_pit_40m")
    r, el = mc.measure(sc, mc.Draws.none(1))
    sol = mc.plan_all(sc, r, el, "finite", None, 1)[0]
    assert sol is not None and sol.feasible
    plan = from_solution(sol, plan_id=3)
    world = imu_log.launched_world(sc, sol, seed=2, release_at_s=RELEASE_S, spin_start_s=SPIN_S, odr_hz=ODR)
    assert world.release_t is not None
    world.advance(world.release_t + plan.ignition_time_s + 1.0)
    _k, t, f, w = world.take_imu_samples()
    return (world, t, f, w), plan, sol


class Rig:
    def __init__(self, tmp: Path, ros_context: Any, executor: Any, overrides: dict[str, Any] | None = None) -> None:
        self.ground = GroundLink(KEY, GroundLinkConfig(tmp / "down", bind_host="127.0.0.1", bind_port=0, bot_port=0))
        provision(tmp / "store")
        self.bot_link = BotLink(
            KEY, BotLinkConfig(tmp / "store", bind_host="127.0.0.1", bind_port=0, ground_port=self.ground.local_port)
        )
        self.ground.bot_address = ("127.0.0.1", self.bot_link.local_port)
        from rclpy.parameter import Parameter

        values = {"camera_backend": "none", "lock_memory": False, **(overrides or {})}
        params = [Parameter(k, value=v) for k, v in values.items()]
        self.node = BotNode(link=self.bot_link, context=ros_context, parameter_overrides=params)
        executor.add_node(self.node)
        self.events: list[GroundEvents] = []

    def command(self, make: Callable[[int], commands.Command], what: str) -> commands.Ack:
        counter = self.ground.submit(make, timeout_s=5.0)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            self.node.on_poll()
            ev = self.ground.poll()
            self.events.append(ev)
            for res in ev.results:
                if res.counter == counter:
                    assert res.ack is not None, f"{what}: no ack"
                    return res.ack
            time.sleep(0.002)
        pytest.fail(f"{what}: no answer")

    def feed(self, world: Any, t0: float, t1: float, until: Callable[[], bool] | None = None) -> None:
        """The world's true samples on its grid, in 50 ms messages, then a poll, as in flight."""
        _w, ts, fs, ws = world
        k0, k1 = int(np.searchsorted(ts, t0)), int(np.searchsorted(ts, t1))
        for k in range(k0, k1, 83):
            sl = slice(k, min(k + 83, k1))
            t, f, w = ts[sl], fs[sl], ws[sl]
            msg = SimpleNamespace(
                first_index=k, t_s=t, ax=f[:, 0], ay=f[:, 1], az=f[:, 2], gx=w[:, 0], gy=w[:, 1], gz=w[:, 2]
            )
            self.node.imu.on_samples(msg)  # the sim IMU backend's /sim/imu_samples callback
            self.node.on_poll()
            self.events.append(self.ground.poll())
            if until is not None and until():
                return

    def telemetry(self, kind: type) -> list[Any]:
        return [r.payload for ev in self.events for r in ev.telemetry if isinstance(r.payload, kind)]


def _plan_upload(plan: IgnitionPlan) -> Callable[[int], commands.Command]:
    return lambda n: commands.PlanUpload(n, plan.to_dict())


def test_a_simulated_flight_through_the_link(flight, tmp_path: Path, ros_context, executor, spin_until) -> None:  # type: ignore[no-untyped-def]
    world, plan, _sol = flight
    from rclpy.node import Node
    from speer_msgs.msg import ActuatorEvent

    rig = Rig(tmp_path, ros_context, executor, {"fire_pulse_s": 0.3})
    watcher = Node("watcher", context=ros_context)
    executor.add_node(watcher)
    got: list[Any] = []
    watcher.create_subscription(ActuatorEvent, "/sim/actuator_events", got.append, 10)
    ack = rig.command(_plan_upload(plan), "plan upload")
    assert ack.accepted and ack.plan_checksum == plan.checksum()  # the checksum echoed to the launcher
    rig.feed(world, 0.0, 0.5)  # at rest: the gyro calibrates
    ack = rig.command(lambda n: commands.Arm(n, plan.plan_id), "arm")
    assert ack.accepted and ack.armed and ack.state == State.ARMED
    rig.feed(world, 0.5, RELEASE_S)  # spinning in the wheels: the rates stream for the spin loop
    rates = rig.telemetry(RateSample)
    assert len(rates) >= 5
    spin = world[0].record.body_rate_radps
    np.testing.assert_allclose(np.mean([r.gyro_radps for r in rates[-3:]], axis=0), spin, atol=0.02)
    # forged trims never reach the core: the link drops them and counts them
    forged = GroundLink(
        auth.LinkKey(b"\x01" * 32, Path("forged.key"), True),
        GroundLinkConfig(tmp_path / "f", bind_host="127.0.0.1", bind_port=0, bot_port=rig.bot_link.local_port),
    )
    forged.submit(lambda n: commands.TrimCommand(n, plan.plan_id, 1, plan.ignition_time_s + 0.05, 0.05, 0.01), 1.0)
    rig.feed(world, RELEASE_S, RELEASE_S + 2.0)
    assert rig.node.core.state == State.COAST
    assert rig.bot_link.stats["forged"] >= 1 and rig.node.core.trims.accepted == 0
    trim = 0.0421
    ack = rig.command(
        lambda n: commands.TrimCommand(n, plan.plan_id, 2, plan.ignition_time_s + trim, trim, 0.005), "trim"
    )
    assert ack.accepted and rig.node.core.trim_s == pytest.approx(trim, abs=1e-12)
    rig.feed(world, RELEASE_S + 2.0, RELEASE_S + 9.0, until=lambda: rig.node.core.state == State.BURN)
    ign = rig.node.core.ignition
    # the sim igniter fires at the sample the core fired on plus the node's read latency after that
    # sample became readable (here the block is read on arrival: processing time only)
    assert ign is not None and len(rig.node.igniter.fired_at) == 1
    assert 0.0 <= rig.node.igniter.fired_at[0] - ign.t_s < 0.05
    # true separation + plan + trim, fired the igniter's mean delay early (the plan's time is thrust onset)
    ideal = world[0].release_t + plan.ignition_time_s + trim - rig.node.core.cfg.igniter_lead_s
    assert rig.node.core.cfg.igniter_lead_s > 0.0 and ign.igniter_lead_s == rig.node.core.cfg.igniter_lead_s
    assert abs(ign.t_s - ideal) <= 1.0 / ODR
    spin_until(lambda: bool(got), 10.0, "EVENT_IGNITE on /sim/actuator_events")
    ev = got[0]
    assert ev.event == ActuatorEvent.EVENT_IGNITE
    assert ev.header.stamp.sec + ev.header.stamp.nanosec * 1e-9 == pytest.approx(rig.node.igniter.fired_at[0], abs=1e-9)
    rig.node.on_telemetry()
    rig.events.append(rig.ground.poll())
    states = rig.telemetry(StateReport)
    assert states and states[-1].state == State.BURN and states[-1].armed and states[-1].free_fall_confirmed
    assert "IGNITION" in states[-1].transition_reason
    # the IMU is frozen from here (no more samples): the pulse still ends, on the node's steady timer
    spin_until(lambda: not rig.node.pulse.energized, 5.0, "the igniter pulse to end with the IMU frozen")
    assert rig.node.core.last_t == pytest.approx(ign.t_s, abs=0.06) and rig.node.pulse.attempts == 1


def test_a_launch_without_arming_never_fires(flight, tmp_path: Path, ros_context, executor) -> None:  # type: ignore[no-untyped-def]
    world, plan, _sol = flight
    rig = Rig(tmp_path, ros_context, executor)
    assert rig.command(_plan_upload(plan), "plan upload").accepted
    rig.feed(world, 0.0, RELEASE_S + 2.0)
    assert rig.node.core.state == State.SAFED and rig.node.igniter.fired_at == []
    ack = rig.command(lambda n: commands.Arm(n, plan.plan_id), "arm in flight")
    assert not ack.accepted and "not in PLAN_LOADED" in ack.message


def test_bad_plans_are_refused_over_the_link(flight, tmp_path: Path, ros_context, executor) -> None:  # type: ignore[no-untyped-def]
    _world, plan, _sol = flight
    rig = Rig(tmp_path, ros_context, executor)
    outside = replace(plan, ignition_time_s=plan.max_coast_time_s + 1.0)
    ack = rig.command(_plan_upload(outside), "plan outside the coast")
    assert not ack.accepted and "outside the coast" in ack.message
    ack = rig.command(lambda n: commands.Arm(n, plan.plan_id), "arm without a plan")
    assert not ack.accepted and rig.node.core.state == State.SAFE


def test_an_imu_with_the_wrong_who_am_i_stops_the_node_at_start(ros_context: Any) -> None:
    from rclpy.parameter import Parameter

    from speer_common.errors import StartupError

    with pytest.raises(StartupError, match=r"I2C bus|WHO_AM_I"):
        BotNode(
            link=SimpleNamespace(close=lambda: None),
            context=ros_context,
            parameter_overrides=[Parameter("imu_backend", value="lsm6dsox_i2c"), Parameter("i2c_bus", value=31)],
        )


def test_an_armed_bot_whose_link_goes_silent_disarms_itself(flight, tmp_path: Path, ros_context, executor) -> None:  # type: ignore[no-untyped-def]
    """Nobody could disarm it any more: after link_loss_disarm_s of silence in the tube it disarms,
    says why in its state, and a launch after that never fires."""
    world, plan, _sol = flight
    rig = Rig(tmp_path, ros_context, executor, {"link_loss_disarm_s": 1.0})
    assert rig.command(_plan_upload(plan), "plan upload").accepted
    rig.feed(world, 0.0, 0.5)
    assert rig.command(lambda n: commands.Arm(n, plan.plan_id), "arm").armed
    deadline = time.monotonic() + 5.0
    while rig.node.core.state == State.ARMED and time.monotonic() < deadline:
        rig.node.on_poll()  # the launcher is gone: nothing polls the ground side any more
        time.sleep(0.01)
    assert rig.node.core.state == State.PLAN_LOADED and not rig.node.core.armed
    assert "self-disarm: link to the launcher silent" in rig.node.core.log[-1].reason
    assert rig.node.health.counters["self_disarms"] == 1
    rig.feed(world, 0.5, RELEASE_S + 4.0)
    assert rig.node.core.ignition is None


def test_self_protection_rules() -> None:
    from speer_bot.flight.self_protection import ProtectionConfig, SelfProtection

    p = SelfProtection(ProtectionConfig(arm_timeout_s=120.0, link_loss_disarm_s=10.0))
    assert p.check(State.PLAN_LOADED, False, 0.0, None) is None
    assert p.check(State.ARMED, False, 100.0, 100.0) is None  # armed at 100 s
    assert p.check(State.ARMED, False, 109.0, 108.0) is None
    assert "silent" in (p.check(State.ARMED, False, 119.0, 108.5) or "")
    assert p.check(State.ARMED, True, 119.0, 108.5) is None  # a pulse under way: never act
    assert "without a launch" in (p.check(State.ARMED, False, 221.0, 220.0) or "")
    for after_launch in (State.LAUNCHED, State.COAST, State.BURN):
        assert p.check(after_launch, False, 10_000.0, None) is None
    with pytest.raises(ValueError, match="arm_timeout_s"):
        SelfProtection(ProtectionConfig(arm_timeout_s=0.0))


def _diag_watch(make_node: Any, name: str) -> tuple[list[tuple[float, int, str]], Callable[..., float]]:
    """A /diagnostics subscriber for one status; wait(level, words) -> seconds until it was received."""
    from diagnostic_msgs.msg import DiagnosticArray

    seen: list[tuple[float, int, str]] = []
    peer = make_node(f"diag_peer_{name.split(': ')[1]}")
    peer.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: seen.extend((time.monotonic(), s.level[0], s.message) for s in m.status if s.name == name), 50)
    return seen, lambda level, words: next(t for t, lv, m in seen if lv == level and words in m)


def test_imu_faults_at_idle_reach_diagnostics_within_2_s_and_clear(
    tmp_path: Path, ros_context: Any, executor: Any, make_node: Any, spin_until: Any
) -> None:
    """The real lsm6dsox_i2c backend on the register-level fake (on the host clock), the bot idle in
    SAFE: a wrong WHO_AM_I, a chip that stops answering and a FIFO overrun (the node's reads stalled)
    are each on `bot_node: imu` within 2 s, and cleared within 2 s of going."""
    from speer_bot.drivers.imu import I2cImu
    from speer_sim.emulators.lsm6dsox import FakeLsm6dsoxBus, at_rest

    rig = Rig(tmp_path, ros_context, executor)
    bus = FakeLsm6dsoxBus(at_rest(), time.monotonic)
    rig.node.imu.close()
    rig.node.imu = I2cImu(bus_factory=lambda: bus, clock=time.monotonic)
    rig.node.imu.configure()
    seen, _ = _diag_watch(make_node, "bot_node: imu")

    def wait_for(level: int, words: str, what: str) -> float:
        t0 = time.monotonic()
        spin_until(lambda: any(t >= t0 and lv == level and words in m for t, lv, m in seen), 5.0, what)
        return next(t for t, lv, m in seen if t >= t0 and lv == level and words in m) - t0

    times = {"ok": wait_for(0, "WHO_AM_I 0x6C", "OK")}
    bus.who_am_i = 0x00  # a bus fault that reads zero, or another part at the address
    times["who_am_i"] = wait_for(2, "reads 0x00, expected 0x6C", "ERROR WHO_AM_I")
    bus.who_am_i = 0x6C
    times["who_am_i cleared"] = wait_for(0, "WHO_AM_I 0x6C", "cleared")
    bus.nack = True  # unplugged: every transfer NACKs
    times["no answer"] = wait_for(2, "IMU not answering at 0x6A", "ERROR not answering")
    bus.nack = False
    times["no answer cleared"] = wait_for(0, "WHO_AM_I 0x6C", "cleared (after the overrun the gap caused)")
    n0 = rig.node.imu.counters["overflows"]
    with rig.node.loop.paused():  # the flight thread stalls (a loaded Pi): the 512-word FIFO (0.15 s) overflows
        time.sleep(0.3)
    times["overrun (from the stall's end)"] = wait_for(1, "IMU FIFO overrun", "WARN overrun")
    times["overrun cleared"] = wait_for(0, "WHO_AM_I 0x6C", "overrun cleared")
    print("imu idle health, s:", {k: round(v, 3) for k, v in times.items()})
    assert all(v < 2.0 for v in times.values()), times
    assert rig.node.imu.counters["overflows"] > n0 and rig.node.core.state == State.SAFE
    assert rig.node.diagnostics.health.errors["BackendError"] >= 1  # the failed reads, counted on the bot status


def test_modem_faults_at_idle_reach_diagnostics_within_2_s_and_clear(
    tmp_path: Path, ros_context: Any, executor: Any, make_node: Any, spin_until: Any
) -> None:
    """The real ec25_serial backend on the byte-exact emulator over a pty, the bot idle: a modem that
    drops off the network, one denied, and one that stops answering are each on `bot_node: modem`
    within 2 s and cleared within 2 s; the IMU path is never held by the silent modem."""
    from speer_sim.emulators.ec25 import Ec25Emulator, PtyModem

    emu = Ec25Emulator(rssi=20, stat=1)
    modem = PtyModem(emu)
    try:
        rig = Rig(tmp_path, ros_context, executor, {"modem_backend": "ec25_serial", "modem_port": modem.port})
        seen, _ = _diag_watch(make_node, "bot_node: modem")

        def wait_for(level: int, words: str, what: str) -> float:
            t0 = time.monotonic()
            spin_until(lambda: any(t >= t0 and lv == level and words in m for t, lv, m in seen), 5.0, what)
            return next(t for t, lv, m in seen if t >= t0 and lv == level and words in m) - t0

        times = {"ok": wait_for(0, "registered (home), -73 dBm", "OK")}
        emu.stat = 2
        times["searching"] = wait_for(1, "modem not registered: +CEREG stat 2 (searching)", "WARN not registered")
        emu.stat = 3
        times["denied"] = wait_for(2, "modem registration denied", "ERROR denied")
        emu.stat = 5
        times["roaming ok"] = wait_for(0, "registered (roaming)", "cleared")
        polled: list[float] = []
        collect = rig.node._collect_frame  # called by every IMU poll: its times show the poll's pace
        rig.node._collect_frame = lambda: (polled.append(time.monotonic()), collect())[1]  # type: ignore[method-assign]
        emu.silent = True
        times["not answering"] = wait_for(2, "modem not answering", "ERROR not answering")
        spin_until(lambda: rig.node.modem_judge.timed_out, 5.0, "the query's own timeout")
        assert len(polled) > 50 and float(np.max(np.diff(polled))) < 0.2  # 100 Hz polls never waited on the modem
        emu.silent = False
        times["not answering cleared"] = wait_for(0, "registered (roaming)", "cleared")
        print("modem idle health, s:", {k: round(v, 3) for k, v in times.items()})
        assert all(v < 2.0 for v in times.values()), times
        assert rig.node.registration == 5 and rig.node.rssi_dbm == -73.0
    finally:
        modem.close()


class _StillCamera:
    """A camera backend that returns a grey frame of the node's size (the sidecar is what is tested)."""

    def __init__(self, width: int, height: int) -> None:
        self.frame = np.full((height, width, 3), 128, dtype=np.uint8)

    def read(self) -> Any:
        return self.frame

    def close(self) -> None:
        pass


def test_each_frame_has_a_sidecar_whose_attitude_matches_the_worlds_truth(  # type: ignore[no-untyped-def]
        flight, tmp_path: Path, ros_context, executor) -> None:
    """The estimate starts at the plan's loading attitude at the gyro's calibration and follows the
    spin-up in the wheels, the stroke and the coast; its error against the world's truth (launch
    frame of this launch) stays within its stated sigma."""
    import json
    import math

    from speer_common.frame_sidecar import parse
    from speer_common.loading import upload_plan
    from speer_sim.dynamics.rigid_body import quat_conj, quat_mul
    from speer_sim.dynamics.spin_transfer import launch_to_terrain

    world, _plan, sol = flight
    plan = upload_plan(sol, plan_id=3)  # what the sequencer uploads: with the loader's attitude
    assert plan.loading_attitude is not None
    rig = Rig(tmp_path, ros_context, executor, {"camera_hz": 1.0, "camera_width": 320, "camera_height": 240})
    assert (int(rig.node.params["camera_width"]), int(rig.node.params["camera_height"])) == (320, 240)
    rig.node.camera = _StillCamera(320, 240)  # type: ignore[assignment]
    assert rig.command(_plan_upload(plan), "plan upload").accepted
    rig.feed(world, 0.0, 0.5)  # at rest in the loader: the gyro calibrates, the estimate starts
    assert rig.node.attitude.valid and rig.node.core.gyro_calibrations >= 1
    assert rig.command(lambda n: commands.Arm(n, plan.plan_id), "arm").accepted
    from speer_common.loading import plan_loading_attitude
    from speer_sim.world.world import SimWorld

    sc = scenario.load("test_pit_40m")

    def truth_q(t_s: float) -> Any:
        """The bot's true attitude at t_s, launch frame: a world in the wheels before the release
        (launched_world advances to it), the launched one after."""
        if t_s >= RELEASE_S:
            w = imu_log.launched_world(sc, sol, seed=2, release_at_s=RELEASE_S, spin_start_s=SPIN_S, odr_hz=ODR)
        else:
            w = SimWorld(sc, seed=2, noise=True, imu_odr_hz=ODR)
            w.set_elevation(sol.launch_angle_rad)
            w.set_preload(float(w.truth.compression_m(sol.stepper_target_microsteps)))
            w.load_attitude(plan_loading_attitude(sol))
            w.advance(min(t_s, SPIN_S))
            if t_s >= SPIN_S:
                w.set_wheels(*sol.wheel_speeds_radps)
        w.advance(t_s)
        return quat_mul(quat_conj(launch_to_terrain(w.azimuth_rad)[None, :]), w.bot().q[None, :])[0]

    errors, looks = [], []
    for t_cap in (0.55, 0.9, RELEASE_S + 0.5, RELEASE_S + 1.5):
        rig.feed(world, rig.node.core.last_t + 1e-6, t_cap)
        rig.node.on_camera()
        if rig.node._look_pending:  # in flight the frame waits for the spin phase nearest nadir
            delay = rig.node.timer_look.timer_period_ns * 1e-9
            assert 0.0 < delay < 1.0 / 1.0  # within one frame period (camera_hz 1)
            rig.feed(world, rig.node.core.last_t + 1e-6, t_cap + delay)
            rig.node._on_look()
            looks.append((rig.node._frames, rig.node._last_rate.copy()))
        job = rig.node._camera_job
        assert job is not None
        job.result(timeout=5.0)
        rig.node._collect_frame()
    files = sorted((tmp_path / "store" / "files").glob("cam0_*.json"))
    assert [f.name for f in files] == [f"cam0_{k:06d}.json" for k in range(4)]
    for f in files:
        raw = f.read_bytes()
        doc = json.loads(raw)
        assert list(doc) == ["format", "image", "bot_id", "plan_id", "imu_time_s", "t_since_separation_s", "state",
                             "attitude_wxyz", "attitude_sigma_rad", "camera"]
        assert doc["camera"] == {"boresight_body": [0.0, 0.0, -1.0], "optical_x_body": [1.0, 0.0, 0.0],
                                 "width": 320, "height": 240}
        side = parse(raw)
        assert side.image == f.name.replace(".json", ".jpg") and (tmp_path / "store" / "files" / side.image).exists()
        assert side.plan_id == plan.plan_id and side.bot_id == 1
        assert side.attitude_wxyz is not None and side.attitude_sigma_rad is not None
        assert (side.t_since_separation_s is None) == (side.state == "ARMED")
        q_true = truth_q(side.imu_time_s)
        dot = abs(float(np.dot(q_true, side.attitude_wxyz)))
        err = 2.0 * math.acos(min(1.0, dot))
        errors.append((side.state, err, side.attitude_sigma_rad))
    print("sidecar attitude errors (state, rad, sigma rad):", errors)
    in_wheels = [e for e in errors if e[0] == "ARMED"]
    assert len(in_wheels) == 2 and in_wheels[0][1] < 1e-3  # 0.05 s after the calibration: the loading attitude
    assert all(err < 3.0 * math.sqrt(3.0) * sigma for _s, err, sigma in in_wheels), errors
    # out of the tube the estimate starts again at the loading attitude at the release (the latch is
    # phased to the spin, as the world's release models it): the flown frames match the truth too
    flown = [e for e in errors if e[0] != "ARMED"]
    assert len(flown) == 2 and all(err < 3.0 * math.sqrt(3.0) * sigma for _s, err, sigma in flown), errors
    # a flown frame that waited was opened at its turn's closest approach to nadir (the truth's
    # boresight over the turn around the capture, at the constant body rate of the coast; a frame
    # whose best phase within its period is now is taken at once)
    from scipy.spatial.transform import Rotation

    assert looks and all(k >= 2 for k, _w in looks)  # out of the tube only
    for k, w in looks:
        side = parse(files[k].read_bytes())
        qw, qx, qy, qz = truth_q(side.imu_time_s)
        period = 2 * math.pi / float(np.linalg.norm(w))
        tau = np.linspace(-0.5 * period, 0.5 * period, 721)
        down = (Rotation.from_quat([qx, qy, qz, qw]) * Rotation.from_rotvec(np.outer(tau, w))).apply([0, 0, -1.0])
        cos_now, cos_best = -float(down[360, 2]), -float(np.min(down[:, 2]))
        assert math.degrees(math.acos(min(1.0, cos_now))) < math.degrees(math.acos(min(1.0, cos_best))) + 10.0, (
            cos_now, cos_best)
    assert rig.node.attitude.counters.get("exit_anchors") == 1


def test_the_real_imu_backend_on_the_register_emulator_fires_at_the_scheduled_instant(
    tmp_path: Path, ros_context: Any, executor: Any, spin_until: Any
) -> None:
    """bot_node's flight loop with the real lsm6dsox_i2c backend on the register-level fake, on
    CLOCK_MONOTONIC: a launch 1.2 s after the node starts; the core in COAST schedules the fire at
    its instant (the driver's clock is monotonic), the fire is confirmed then and lands at or after
    it, once; the flight loop's status says what real-time it got."""
    from coast_profile import plan as coast_plan

    from speer_bot.drivers.imu import IMU_BACKENDS, I2cImu
    from speer_sim.emulators.lsm6dsox import FakeLsm6dsoxBus

    t_launch = time.monotonic() + 1.5
    rng = np.random.default_rng(5)  # a chip's noise: a constant output is a stuck IMU to the core

    def source(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tl = t - t_launch
        f = np.zeros((t.size, 3))
        f[:, 2] = np.where(tl < 0.0, 1.62, 0.0)
        push = (tl >= 0.0) & (tl < 0.025)
        f[push, 0] = 190.0 * np.cos(tl[push] / 0.025 * np.pi / 2)
        w = np.zeros((t.size, 3))
        w[tl >= -0.4, 2] = 3.8
        return f + rng.normal(0, 0.02, f.shape), w + rng.normal(0, 0.002, w.shape)

    EMULATED_BUS.append(FakeLsm6dsoxBus(source, time.monotonic))
    if "emulated_i2c" not in IMU_BACKENDS.names():  # the real driver, on the fake bus of this test
        IMU_BACKENDS.register("emulated_i2c")(lambda **_kw: I2cImu(bus_factory=lambda: EMULATED_BUS[-1]))
    rig = Rig(tmp_path, ros_context, executor, {"imu_backend": "emulated_i2c"})
    assert rig.node.loop.clock_map is not None and rig.node.loop.running
    plan = coast_plan()
    ack = rig.command(_plan_upload(plan), "plan upload")
    assert ack.accepted
    spin_until(lambda: rig.node.core.gyro_calibrated, 3.0, "the gyro calibrated at rest")
    assert rig.command(lambda n: commands.Arm(n, plan.plan_id), "arm").accepted
    spin_until(lambda: rig.node.loop.outcomes, 5.0, "the scheduled fire's outcome")
    spin_until(lambda: rig.node.core.state == State.BURN, 2.0, "the core's own order")
    out = rig.node.loop.outcomes[0]
    ign = rig.node.core.ignition
    assert ign is not None and rig.node.loop.counters["schedules"] == 1
    assert out.fire_imu_s == pytest.approx(ign.t_s, abs=2.0 / 1660.0)  # the instant the core's samples reached
    fired_at = rig.node.igniter.fired_at
    print("scheduled fire:", out, "flight loop:", rig.node.loop_health.message)
    assert len(fired_at) == 1  # one order per flight: the schedule's or the sample's, never both
    if out.fired:  # refused only when this shared machine woke it late or read the FIFO late (stale samples)
        assert out.error_ns is not None and out.error_ns >= 0 and fired_at[0] >= out.fire_imu_s
    else:  # then the sample path fired, on the core's own order
        assert ("late" in out.reason or "stale" in out.reason) and fired_at[0] == ign.t_s, out
    assert rig.node.loop_health.values["ignition_scheduler"] == "on"
