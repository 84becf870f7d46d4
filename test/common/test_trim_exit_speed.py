"""The trim rule and the exit-speed cores (their contracts): accept what is sound, refuse the rest
with a reason, never raise on bad numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from speer_common.exit_speed import bot_imu, light_gate
from speer_common.exit_speed.light_gate import GateEdge, LightGateConfig
from speer_common.trim import TrimPolicy, check_trim

# ---------------------------------------------------------------- trim


def test_trim_within_bound_and_before_deadline_is_accepted() -> None:
    d = check_trim(8.0, 8.1, 0.5)
    assert d.accepted and d.reason == ""


@pytest.mark.parametrize(
    ("planned", "new", "now", "words"),
    [
        (8.0, 8.2, 0.5, "out of bound"),
        (8.0, 7.8, 0.5, "out of bound"),
        (8.0, 8.05, 7.5, "late"),
        (8.0, math.nan, 0.5, "not finite"),
        (math.inf, 8.0, 0.5, "not finite"),
        (8.0, 8.0, -0.1, "backwards"),
    ],
)
def test_trim_refusals_name_the_reason(planned: float, new: float, now: float, words: str) -> None:
    d = check_trim(planned, new, now)
    assert not d.accepted and words in d.reason


def test_trim_into_the_past_is_refused_even_within_bound() -> None:
    pol = TrimPolicy(max_abs_trim_s=0.5, deadline_before_ignition_s=0.0)
    d = check_trim(0.3, 0.1, 0.2, pol)
    assert not d.accepted and "not after now" in d.reason


def test_trim_policy_is_configurable() -> None:
    assert check_trim(8.0, 8.3, 0.5, TrimPolicy(max_abs_trim_s=0.4)).accepted
    long_deadline = TrimPolicy(deadline_before_ignition_s=3.0, deadline_share_of_ignition=1.0)
    assert not check_trim(8.0, 8.05, 5.5, long_deadline).accepted
    with pytest.raises(ValueError, match="max_abs_trim_s"):
        TrimPolicy(max_abs_trim_s=-1.0)


def test_a_short_coast_keeps_a_share_of_it_for_the_trim_not_a_fixed_second() -> None:
    """An Earth flight ignites ~1.4 s after separation and the light gates read ~0.7 s in: a fixed
    1 s deadline would refuse every trim. The deadline shrinks with the coast down to the link's
    floor; a lunar coast (ignition 7 s) keeps the whole second."""
    pol = TrimPolicy()
    assert pol.deadline_s(7.2) == pytest.approx(1.0) and pol.deadline_s(1.41) == pytest.approx(0.423)
    assert pol.deadline_s(0.5) == pytest.approx(0.25)
    assert check_trim(1.41, 1.43, 0.8).accepted
    late = check_trim(1.41, 1.43, 1.0)
    assert not late.accepted and "0.423 s before the planned ignition" in late.reason
    assert not check_trim(7.2, 7.21, 6.3).accepted  # the Moon's second is unchanged


# ---------------------------------------------------------------- light gate


def _edges(v: float, spacing: float, t0_ns: int = 1_000_000_000, length: float = 0.08) -> list[GateEdge]:
    """Edges of a bot moving at constant v: leading edges then trailing edges (length = diameter)."""
    dt = spacing / v
    lead0, lead1 = t0_ns, t0_ns + round(dt * 1e9)
    trail = round(length / v * 1e9)
    return [
        GateEdge(0, True, lead0),
        GateEdge(1, True, lead1),
        GateEdge(0, False, lead0 + trail),
        GateEdge(1, False, lead1 + trail),
    ]


def test_light_gate_speed_from_both_edge_pairs() -> None:
    est = light_gate.estimate(_edges(3.45, 0.030), 3.4)
    assert est.valid, est.reason
    assert est.speed_mps == pytest.approx(3.45, rel=1e-6)
    assert est.separation_s == pytest.approx(1.0 + 0.030 / 3.45, abs=1e-9)
    # 20 us jitter over an 8.7 ms interval, two intervals, 0.1 mm of 30 mm spacing
    dt = 0.030 / 3.45
    expected = 3.45 * math.hypot(1e-4 / 0.030, math.sqrt(2.0 * (20e-6) ** 2 / (dt * dt * 2)))
    assert est.sigma_mps == pytest.approx(expected, rel=1e-6)


def test_light_gate_refers_the_speed_to_the_muzzle_gate() -> None:
    """Decelerating at g sin(theta) between the gates, the bot is faster at gate 0 than at gate 1;
    the mean over the interval holds at its middle."""
    g, th, v1, s = 1.62, math.radians(49.0), 3.45, 0.030
    a = g * math.sin(th)
    # crossing times for a decelerating body that passes gate 1 at v1: v0 = v1 + a dt, s = v1 dt + a dt^2 / 2
    dt = (-v1 + math.sqrt(v1 * v1 + 2 * a * s)) / a
    edges = [GateEdge(0, True, 0), GateEdge(1, True, round(dt * 1e9))]
    est = light_gate.estimate(edges, 3.4, launch_angle_rad=th, gravity_mps2=g)
    # the midpoint speed is v1 + a dt / 2, i.e. the correction gives back v1 to second order
    assert est.speed_mps == pytest.approx(v1, abs=2e-5)
    naive = light_gate.estimate(edges, 3.4)
    assert naive.speed_mps > est.speed_mps + 5e-3
    # the muzzle gate 35 mm past separation: the bot left the plate faster, and earlier
    cfg = LightGateConfig(muzzle_gate_after_separation_m=0.035)
    back = light_gate.estimate(edges, 3.4, cfg, launch_angle_rad=th, gravity_mps2=g)
    assert back.speed_mps == pytest.approx(math.sqrt(v1 * v1 + 2 * a * 0.035), abs=2e-5)
    assert back.separation_s == pytest.approx(est.separation_s - (back.speed_mps - v1) / a, abs=1e-6)


@pytest.mark.parametrize(
    ("edges", "words"),
    [
        ([], "no gate edges"),
        ([GateEdge(0, True, 10), GateEdge(0, False, 30)], "only gate 0 fired"),
        ([GateEdge(1, True, 10)], "only gate 1 fired"),
        ([GateEdge(0, True, 100), GateEdge(1, True, 100)], "not positive"),
        ([GateEdge(1, True, 50), GateEdge(0, True, 100)], "not positive"),
        ([GateEdge(0, True, 100), GateEdge(0, False, 50), GateEdge(1, True, 9_000_000)], "backwards"),
        ([GateEdge(2, True, 100)], "unknown gate"),
    ],
)
def test_light_gate_refusals(edges: list[GateEdge], words: str) -> None:
    est = light_gate.estimate(edges, 3.4)
    assert not est.valid and words in est.reason
    assert math.isnan(est.speed_mps)


def test_light_gate_implausible_speed_is_refused() -> None:
    est = light_gate.estimate(_edges(4.5, 0.030), 3.45)
    assert not est.valid and "implausible" in est.reason and "+30.4 %" in est.reason


def test_light_gate_config_refuses_a_bad_spacing() -> None:
    with pytest.raises(ValueError, match="spacing_m"):
        LightGateConfig(spacing_m=0.0)


# ---------------------------------------------------------------- bot IMU


def _pulse(
    v_target: float, theta: float, g: float, odr: float, u_body: np.ndarray, phase: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, float]:
    """An independent stroke: a cosine push over a quarter period (a spring released from rest), whose
    integral minus gravity is v_target; read like the LSM6DSOX (noise, per-axis 16 g clip, LSB)."""
    omega = 60.0
    amp = (v_target + g * math.sin(theta) * 0.5 * math.pi / omega) * omega
    t_sep = 0.5 * math.pi / omega
    t = (phase + np.arange(-6, 60)) / odr
    push = np.where((t >= 0) & (t < t_sep), amp * np.cos(omega * t), 0.0)
    tube = np.array([math.cos(theta), 0.0, math.sin(theta)])
    f = (push - g * math.sin(theta))[:, None] * tube + np.array([0.0, 0.0, g])
    f[t < 0] = [0.0, 0.0, g]
    f[t >= t_sep] = 0.0
    # body frame: rotate so that the tube axis is along u_body (a fixed loading attitude)
    ax = np.cross(tube, u_body)
    sa, ca = np.linalg.norm(ax), float(tube @ u_body)
    k = ax / sa
    km = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    r = np.eye(3) + sa * km + (1 - ca) * km @ km
    fb = f @ r.T
    cfg = bot_imu.BotImuConfig()
    fb = fb + rng.normal(0.0, 0.02, fb.shape) + rng.normal(0.0, 0.1, 3)
    # int16 output registers: a clipped axis reads 32767 LSB (15.99 g), not the nominal 16 g
    fb = np.clip(np.round(fb / cfg.lsb_mps2), -32768, 32767) * cfg.lsb_mps2
    return t, fb, t_sep


@pytest.mark.parametrize(("v_true", "max_sigma"), [(3.45, 0.08), (4.86, 0.15)])  # more clipped: wider
@pytest.mark.parametrize("u_body", [(0.45, 0.3, 0.84), (0.2, 0.3, 0.933), (1.0, 0.0, 0.0)])
def test_bot_imu_recovers_the_speed_of_a_clipped_pulse(
    u_body: tuple[float, float, float], v_true: float, max_sigma: float
) -> None:
    """The clipped axis reads 32767 LSB, 4.5 LSB under 16 g: the estimator must still call it
    clipped (it did not, and integrated a 4.86 m/s stroke's flat top as the push: 0.3 m/s slow)."""
    rng = np.random.default_rng(3)
    u = np.array(u_body) / np.linalg.norm(u_body)
    for phase in (0.1, 0.5, 0.9):
        t, a, t_sep = _pulse(v_true, math.radians(49.0), 1.62, 1660.0, u, phase, rng)
        assert np.any(np.abs(a) >= 32767 * bot_imu.BotImuConfig().lsb_mps2 - 1e-9), "the pulse must clip"
        est = bot_imu.estimate(t, a, v_true, launch_angle_rad=math.radians(49.0), gravity_mps2=1.62)
        assert est.valid, est.reason
        assert abs(est.speed_mps - v_true) < 3.0 * est.sigma_mps + 1e-3
        assert est.sigma_mps < max_sigma  # 1660 Hz: the release lies somewhere in a 0.6 ms gap
        assert abs(est.separation_s - t_sep) < 1.0 / 1660.0


def test_bot_imu_refusals() -> None:
    rng = np.random.default_rng(4)
    th = math.radians(49.0)
    t, a, _ = _pulse(3.45, th, 1.62, 1660.0, np.array([0.6, 0.48, 0.64]), 0.3, rng)
    kw = {"launch_angle_rad": th, "gravity_mps2": 1.62}
    rest = np.tile([0.0, 0.0, 1.62], (t.size, 1))
    assert "no launch pulse" in bot_imu.estimate(t, rest, 3.4, **kw).reason
    never = a.copy()
    never[t > 0.01] = [100.0, 0.0, 0.0]
    assert "never ended" in bot_imu.estimate(t, never, 3.4, **kw).reason
    flat = a.copy()
    pulse = np.linalg.norm(a, axis=1) > 10.0
    flat[pulse] = bot_imu.BotImuConfig().full_scale_mps2
    assert "clipped throughout" in bot_imu.estimate(t, flat, 3.4, **kw).reason
    back = t.copy()
    back[10] = back[9] - 1e-4
    assert "backwards" in bot_imu.estimate(back, a, 3.4, **kw).reason
    nan = a.copy()
    nan[5, 1] = math.nan
    assert "not finite" in bot_imu.estimate(t, nan, 3.4, **kw).reason
    assert "implausible" in bot_imu.estimate(t, a, 2.5, **kw).reason
    assert "expected t" in bot_imu.estimate(t, a[:, :2], 3.4, **kw).reason


def test_contract_messages_carry_the_named_fields() -> None:
    """The contract other engineers code against (TEAM.md): names and types, exactly."""
    from speer_msgs.msg import ExitSpeed, IgnitionTrim

    assert IgnitionTrim.get_fields_and_field_types() == {
        "plan_id": "uint32", "counter": "uint64", "ignition_time_s": "double", "trim_s": "double",
        "sigma_s": "double", "stamp": "builtin_interfaces/Time",
    }
    assert ExitSpeed.get_fields_and_field_types() == {
        "header": "std_msgs/Header", "source": "string", "valid": "boolean", "reason": "string",
        "speed_mps": "double", "sigma_mps": "double",
    }
