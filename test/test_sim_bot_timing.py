"""The bot's IMU-timed clock (bot_timing.py): launch and tube exit detected from sampled, noisy,
clipped specific force; the ignition counts from the detected exit."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from speer_common.config_files import scenario_path
from speer_sim.campaign import montecarlo as mc
from speer_sim.dynamics.spring_launch import launch
from speer_sim.world import scenario
from speer_sim.world.bot_timing import BotTimingParams, LaunchDetection, detect_launch, ignition_after_exit_s
from speer_sim.world.noise import NoiseModel

THETA = math.radians(49.0)


def _detect(
    n: int, odr: float, compression: float = 0.058, bias_mps2: float = 0.0, phase: np.ndarray | None = None
) -> tuple[LaunchDetection, np.ndarray]:
    sc = scenario.load("test_pit_40m")
    tr = sc.truth
    x = np.full(n, compression)
    st = launch(tr.spring(), x, THETA, tr.bot.mass_kg, sc.gravity_mps2, record_pulse=True)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    w_b = np.tile([0.0, 1.5, 3.0], (n, 1))
    ph = np.linspace(0.0, 1.0, n, endpoint=False) if phase is None else phase
    bias = np.zeros((n, 3))
    bias[:, 2] = bias_mps2
    det = detect_launch(
        st,
        np.full(n, THETA),
        0.0,
        q,
        w_b,
        sc.gravity_mps2,
        BotTimingParams(odr_hz=odr),
        NoiseModel(),
        ph,
        bias,
        np.random.default_rng(4),
    )
    return det, st.stroke_time_s


def test_the_bot_clock_starts_at_the_detected_tube_exit() -> None:
    """Over all sample phases the detected exit lies within one sample period after the instant the
    push falls through the exit threshold, itself a little before the true separation."""
    det, stroke = _detect(400, 1660.0)
    assert det.launch_detected.all()
    e = det.exit_error_s * 1e3
    assert e.min() > -1.0 and e.max() < 0.0  # threshold crossing ~0.8 ms before separation, <= 0.6 ms grid
    assert e.max() - e.min() == pytest.approx(1e3 / 1660.0, rel=0.05)
    assert np.std(e) == pytest.approx(1e3 / 1660.0 / math.sqrt(12.0), rel=0.1)  # uniform sample phase
    # the bot measured the stroke (launch start to exit), it did not assume it
    assert np.allclose(det.stroke_measured_s, stroke, atol=2.0 / 1660.0)


def test_a_slower_odr_doubles_the_clock_spread() -> None:
    fast, _ = _detect(400, 1660.0)
    slow, _ = _detect(400, 833.0)
    assert np.std(slow.exit_error_s) == pytest.approx(2.0 * np.std(fast.exit_error_s), rel=0.1)


def test_accelerometer_bias_moves_the_exit_crossing() -> None:
    """A bias against the push lowers |f|: it falls through the exit threshold earlier."""
    ph = np.full(1, 0.3)
    nominal, _ = _detect(1, 1660.0, phase=ph)
    biased, _ = _detect(1, 1660.0, phase=ph, bias_mps2=-8.0)
    assert biased.exit_error_s[0] < nominal.exit_error_s[0]


def test_a_stroke_too_weak_to_detect_never_ignites() -> None:
    det, _ = _detect(3, 1660.0, compression=0.004)
    assert not det.launch_detected.any()
    t = ignition_after_exit_s(np.full(3, 8.0), det)
    assert np.isnan(t).all()


def test_ignition_counts_from_the_detected_exit_plus_the_correction_hook() -> None:
    """The bot can only start its clock on one of its own IMU samples: counted back from the latch,
    ignition - 8 s (and - 2 ms with the correction) falls on that run's sample grid (phase + k) / ODR;
    and physically near the true separation: the push falls through 10 m/s^2 ~0.8 ms before it, the
    sample period adds up to 0.6 ms."""
    n, odr = 8, 1660.0
    det, stroke = _detect(n, odr)
    phase = np.linspace(0.0, 1.0, n, endpoint=False)
    for corr in (None, 0.002):
        hook = None if corr is None else (lambda d, c=corr: np.full(n, c))
        t = ignition_after_exit_s(np.full(n, 8.0), det, hook)
        k = (t + stroke - 8.0 - (corr or 0.0)) * odr - phase  # samples since the latch opened
        np.testing.assert_allclose(k, np.round(k), atol=1e-6)
        assert np.all((t - 8.0 - (corr or 0.0) > -1.0e-3) & (t - 8.0 - (corr or 0.0) < 0.6e-3))


def test_monte_carlo_reports_the_bot_clock() -> None:
    s = mc.summary(mc.run("test_pit_40m", 64, seed=7, workers=1, with_baseline=False))
    c = s["bot_clock"]
    assert c["odr_hz"] == 1660.0 and c["launch_not_detected"] == 0
    assert -1.0 < c["error_ms"]["min"] <= c["error_ms"]["mean"] <= c["error_ms"]["max"] < 0.2
    assert 0.1 < c["error_ms"]["sigma"] < 0.3


@pytest.mark.parametrize(
    ("section", "field", "reason"),
    [
        ({"odr_hz": 1000}, "bot_timing.odr_hz", "not an LSM6DSOX ODR"),
        ({"launch_threshold_mps2": 200.0}, "bot_timing.launch_threshold_mps2", "below full scale"),
        ({"exit_threshold_mps2": 60.0}, "bot_timing.exit_threshold_mps2", "launch_threshold_mps2"),
        ({"odr": 833}, "bot_timing.odr", "unknown field"),
    ],
)
def test_bad_bot_timing_is_named(tmp_path: Path, section: dict, field: str, reason: str) -> None:  # type: ignore[type-arg]
    data = yaml.safe_load(scenario_path("test_pit_40m").read_text())
    data["bot_timing"] = section
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(scenario.ScenarioError) as info:
        scenario.load(str(p))
    assert info.value.field == field and reason in info.value.reason


def test_the_bot_clock_and_the_world_imu_see_one_in_tube_specific_force() -> None:
    """One model of the stroke's specific force (imu_model.in_tube_specific_force) for both: along
    the tube the accelerometer reads exactly the spring's push, across it the tube's support of
    gravity; the world's IMU truth mid-stroke is that force in body axes."""
    from speer_sim.dynamics.rigid_body import quat_rotate
    from speer_sim.sensors.imu_model import ImuTruth, in_tube_specific_force, tube_axis

    g, az = 1.62, math.radians(30.0)
    push = np.array([[200.0, 100.0], [50.0, 0.0]])
    th = np.array([THETA, math.radians(20.0)])
    f = in_tube_specific_force(push, th[:, None], az, g)
    tube = tube_axis(th, az)[:, None, :]
    np.testing.assert_allclose(np.sum(f * tube, axis=-1), push, atol=1e-12)
    across = f - np.sum(f * tube, axis=-1)[..., None] * tube
    up = np.array([0.0, 0.0, g])
    np.testing.assert_allclose(across, np.broadcast_to(up - np.sum(up * tube, axis=-1)[..., None] * tube, f.shape))
    sc = scenario.load("test_pit_40m")
    tr = sc.truth
    st = launch(tr.spring(), np.array([0.058]), THETA, tr.bot.mass_kg, g, record_pulse=True)
    t_sep = float(st.stroke_time_s[0])
    q0 = np.array([math.cos(0.4), 0.0, math.sin(0.4), 0.0])
    imu = ImuTruth(
        q0, np.zeros(3), THETA, st.pulse_t_s, st.pulse_accel_mps2[0], t_sep, None, 0.0, 1.0, 9.0, g, np.zeros(3), az
    )
    t_mid = 0.5 * t_sep
    f_b, _w = imu.sample(np.array([t_mid - t_sep]))
    a_mid = np.interp(t_mid, st.pulse_t_s, st.pulse_accel_mps2[0])
    expect = in_tube_specific_force(np.array([a_mid]), THETA, az, g)
    np.testing.assert_allclose(quat_rotate(q0[None, :], f_b), expect, atol=1e-9)
