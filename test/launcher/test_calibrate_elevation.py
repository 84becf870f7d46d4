"""`calibrate servo elevation` from mission recordings: the bot's accelerometer at rest in the tube,
drawn by the simulator's own IMU model (its 20 mg zero-g offset, noise and quantisation), gives each
launch's true elevation and the offset; the table comes out of servo_fit; degenerate data is refused."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from speer_common.loading import plan_loading_attitude
from speer_common.plan import InputError, LaunchSite
from speer_launcher.calibration import elevation_fit
from speer_launcher.flight_dynamics.solver import solve
from speer_sim.dynamics.rigid_body import quat_conj, quat_mul, quat_rotate
from speer_sim.dynamics.spin_transfer import elevation_turn
from speer_sim.sensors.imu_model import ImuModel, ImuSpec
from speer_sim.world import scenario
from speer_sim.world.noise import NoiseModel

REPO = Path(__file__).resolve().parents[2]
RATE_HZ = 50.0  # the bot's raw IMU telemetry (/bot/imu_raw)


def _plans(angles_deg: list[float]) -> list:  # type: ignore[type-arg]
    sc = scenario.load("test_pit_40m")
    return [solve(LaunchSite(20.0, -40.0), sc.geometry, sc.motor_file, gravity_mps2=sc.gravity_mps2,
                  angle_rad=math.radians(a)) for a in angles_deg]


def _rest(q_load: np.ndarray, err_rad: float, g: float, imu: ImuModel, rng: np.random.Generator,
          n: int = 45) -> np.ndarray:
    """n accelerometer samples of the bot at rest, loaded at q_load in a tube err_rad off."""
    q = quat_mul(elevation_turn(err_rad)[None, :], q_load[None, :])[0]
    f = quat_rotate(quat_conj(q)[None, :], np.array([[0.0, 0.0, g]]))[0]
    a, _w, _ac, _gc = imu.measure(np.tile(f, (n, 1)), np.zeros((n, 3)), rng)
    return a


def _draw(angles_deg: list[float], errs_deg: list[float], seed: int = 3) -> tuple[list, ImuModel]:  # type: ignore[type-arg]
    rng = np.random.default_rng(seed)
    imu = ImuModel.draw(ImuSpec(), NoiseModel(), rng)
    plans = _plans(angles_deg)
    out = []
    for p, e in zip(plans, errs_deg, strict=True):
        q = np.asarray(plan_loading_attitude(p), dtype=float)
        out.append((p, q, _rest(q, math.radians(e), p.gravity_mps2, imu, rng)))
    return out, imu


def _window(p, q, acc, pulse_s: float) -> elevation_fit.RestWindow:  # type: ignore[no-untyped-def]
    sem = float(np.max(np.std(acc, axis=0, ddof=1))) / math.sqrt(acc.shape[0])
    return elevation_fit.RestWindow("synthetic", pulse_s, float(p.launch_angle_rad), tuple(float(c) for c in q),
                                    tuple(float(v) for v in acc.mean(axis=0)), sem, acc.shape[0], p.gravity_mps2)


def test_the_true_angles_and_the_accelerometer_offset_are_recovered() -> None:
    """Four launches (Moon, 1.62 m/s^2: the 20 mg offset alone would read as 7 deg), each servo
    error recovered within 3 sigma, the sigma under 0.2 deg from 0.9 s at 50 Hz (the accelerometer's
    noise over 1.62 m/s^2; on Earth it is 6x smaller), the offset within 3 sigma."""
    angles, errs = [30.0, 40.0, 50.0, 60.0], [0.35, -0.20, 0.10, 0.50]
    drawn, imu = _draw(angles, errs)
    ws = [_window(p, q, a, 1.2e-3 + 1e-4 * i) for i, (p, q, a) in enumerate(drawn)]
    fit = elevation_fit.fit(ws, 1.62)
    got = np.degrees(fit.offset_rad)
    sig = np.degrees(fit.sigma_rad)
    assert np.all(np.abs(got - np.array(errs)) <= np.maximum(3 * sig, 0.02)), (got, sig)
    assert np.all(sig < 0.2), sig
    assert np.all(np.abs(fit.accel_offset_mps2 - imu.accel_bias_mps2) <= 3 * fit.accel_offset_sigma_mps2 + 2e-3)
    # the naive reading (the offset ignored) is what the fit is for: degrees off on the Moon
    naive = [math.degrees(math.asin(np.clip(np.dot(a.mean(axis=0), _tube_in_body(q, p)) / 1.62, -1, 1)))
             for p, q, a in drawn]
    assert max(abs(n - (a + e)) for n, a, e in zip(naive, angles, errs, strict=True)) > 0.5


def _tube_in_body(q: np.ndarray, p) -> np.ndarray:  # type: ignore[no-untyped-def]
    th = float(p.launch_angle_rad)
    return quat_rotate(quat_conj(q)[None, :], np.array([[math.cos(th), 0.0, math.sin(th)]]))[0]


def test_degenerate_launches_are_refused_with_the_reason() -> None:
    drawn, _ = _draw([40.0, 41.0, 42.0], [0.0, 0.0, 0.0])
    ws = [_window(p, q, a, 1.2e-3 + 1e-4 * i) for i, (p, q, a) in enumerate(drawn)]
    with pytest.raises(InputError, match="span less than 5 deg"):
        elevation_fit.fit(ws, 1.62)
    with pytest.raises(InputError, match="at least 2 launches"):
        elevation_fit.fit(ws[:1], 1.62)
    with pytest.raises(InputError, match=r"not the 9\.81 m/s"):  # Moon launches read as Earth's
        elevation_fit.fit(ws, 9.81)


def _write_recording(path: Path, p, q: np.ndarray, acc: np.ndarray, pulse_s: float,  # type: ignore[no-untyped-def]
                     with_imu: bool = True) -> None:
    """The topics the graph records around a launch's gyro calibration: the aim node settled at the
    plan's elevation with its pulse, the bot's raw IMU at 50 Hz, then the spin node's first setpoint."""
    from builtin_interfaces.msg import Time
    from mcap.writer import Writer
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu
    from speer_msgs.msg import AimState, WheelState

    from speer_launcher.nodes.trajectory_solver_node import solution_to_msg

    def stamp(t: float) -> Time:
        return Time(sec=int(t), nanosec=round((t % 1.0) * 1e9))

    with path.open("wb") as fh:
        w = Writer(fh)
        w.start()
        ch = {}
        for topic, schema in (("/launcher/aim_state", "speer_msgs/msg/AimState"),
                              ("/bot/imu_raw", "sensor_msgs/msg/Imu"),
                              ("/launcher/wheel_state", "speer_msgs/msg/WheelState"),
                              ("/launcher/solution", "speer_msgs/msg/LaunchSolution")):
            ch[topic] = w.register_channel(topic, "cdr", w.register_schema(schema, "ros2msg", b""))

        def put(topic: str, t: float, msg: object) -> None:
            ns = int(t * 1e9)
            w.add_message(ch[topic], log_time=ns, data=serialize_message(msg), publish_time=ns)

        put("/launcher/solution", 99.0, solution_to_msg(p))
        t0 = 100.0
        for k in range(int(2.0 * 10)):  # aim_state at 10 Hz, settled
            m = AimState(target_elevation_rad=float(p.launch_angle_rad), elevation_rad=float(p.launch_angle_rad),
                         at_target=True, latch_closed=True, elevation_servo_pulse_s=pulse_s)
            m.header.stamp = stamp(t0 + 0.1 * k)
            put("/launcher/aim_state", t0 + 0.1 * k, m)
        if with_imu:
            for k, a in enumerate(acc):
                t = t0 + 1.0 + k / RATE_HZ
                m = Imu()
                m.header.stamp = stamp(t)
                m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = (float(v) for v in a)
                put("/bot/imu_raw", t, m)
        spin = t0 + 1.0 + acc.shape[0] / RATE_HZ + 0.06
        ws = WheelState(phase="spinning")
        ws.header.stamp = stamp(spin)
        ws.target_radps = [5.0, -2.0]
        put("/launcher/wheel_state", spin, ws)
        w.finish()


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(REPO / "bin" / "speer"), "calibrate", "servo", "elevation", *args],
                          capture_output=True, text=True, timeout=120)


def test_the_cli_fits_the_table_from_recordings_and_refuses_what_cannot_fit(tmp_path: Path) -> None:
    angles, errs = [30.0, 45.0, 60.0], [0.30, 0.30, 0.30]  # a horn 0.3 deg high
    drawn, _ = _draw(angles, errs, seed=5)
    paths = []
    for i, (p, q, a) in enumerate(drawn):
        paths.append(tmp_path / f"launch{i}.mcap")
        _write_recording(paths[-1], p, q, a, 1.2e-3 + 2e-4 * i)
    patch = tmp_path / "aim_patch.yaml"
    r = _cli(*map(str, paths), "--patch", str(patch), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    got = [x["angle_deg"] - x["commanded_deg"] for x in out["launches"]]
    assert all(abs(g - 0.30) < 3 * x["sigma_deg"] for g, x in zip(got, out["launches"], strict=True)), out
    import yaml

    params = yaml.safe_load(patch.read_text())["aim"]["ros__parameters"]
    assert params["elevation_cal_pulse_s"] == pytest.approx([1.2e-3, 1.4e-3, 1.6e-3], abs=1e-9)
    assert params["elevation_cal_angle_rad"] == pytest.approx([math.radians(a + 0.3) for a in angles], abs=6e-3)
    # two recordings make no table of three points; a recording without the bot's IMU names it
    two = _cli(*map(str, paths[:2]))
    assert two.returncode == 2 and "at least 3" in two.stderr, two.stderr
    bare = tmp_path / "no_imu.mcap"
    _write_recording(bare, *drawn[0], 1.2e-3, with_imu=False)
    r = _cli(str(bare), *map(str, paths[1:]))
    assert r.returncode == 2 and "/bot/imu_raw" in r.stderr, r.stderr
    tilt = subprocess.run([str(REPO / "bin" / "speer"), "calibrate", "servo", "tilt", *map(str, paths)],
                          capture_output=True, text=True, timeout=120)
    assert tilt.returncode == 2 and "inclinometer" in tilt.stderr, tilt.stderr
