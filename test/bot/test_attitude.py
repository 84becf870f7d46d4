"""The bot's attitude estimator (speer_bot/flight/attitude.py) against known rotation histories."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from speer_bot.flight.attitude import (
    AttitudeError,
    AttitudeEstimator,
    ErrorModel,
    _prefix_products,
    hamilton,
    quat_exp,
)

ODR_HZ = 1660.0
SPIN_RADPS = 9.0  # the plans' spin
PRECESSION_RADPS = 1.3
HALF_CONE_RAD = math.radians(20.0)  # body -z sweeps a ~40 deg cone about the spin axis
Q_LOAD = Rotation.from_euler("zyx", [0.4, -0.7, 0.2])  # body -> launch at rest in the loader


def _truth(t: np.ndarray) -> tuple[Rotation, np.ndarray]:
    """A spin plus a coning: q(t) = q_load * Rz(p t) * Rx(eps) * Rz(s t) * Rx(eps)^-1, so q(0) = q_load
    and the body axis precesses at p on a cone of half-angle eps while the body spins at s.
    Body rates: C^T B^T (p z) + s z with B = Rx(eps), C = Rz(s t) ... then un-tilted: exact."""
    b = Rotation.from_rotvec([HALF_CONE_RAD, 0.0, 0.0])
    c = Rotation.from_rotvec(np.outer(SPIN_RADPS * t, [0.0, 0.0, 1.0]))
    a = Rotation.from_rotvec(np.outer(PRECESSION_RADPS * t, [0.0, 0.0, 1.0]))
    q = Q_LOAD * a * b * c * b.inv()
    # omega_body of A B C B^-1: B C^-1 B^-1 (p z) ... the rate of A seen in the final body, plus
    # the rate of C (s z in C's frame) seen through B^-1
    w = (b * c.inv() * b.inv()).apply([0.0, 0.0, PRECESSION_RADPS]) + b.apply([0.0, 0.0, SPIN_RADPS])
    return q, w


def _times(duration_s: float, rng: np.random.Generator) -> np.ndarray:
    n = int(duration_s * ODR_HZ)
    return (np.arange(1, n + 1) + rng.uniform(-0.05, 0.05, n)) / ODR_HZ  # the ODR's jitter


def _wxyz(r: Rotation) -> tuple[float, float, float, float]:
    x, y, z, w = r.as_quat()
    return (float(w), float(x), float(y), float(z))


def _feed(est: AttitudeEstimator, t: np.ndarray, w: np.ndarray, rng: np.random.Generator) -> None:
    i = 0
    while i < t.size:  # blocks of the node's sizes: 1-40 samples
        k = int(rng.integers(1, 40))
        est.update(t[i : i + k], w[i : i + k])
        i += k


def _angle_error(est_wxyz: tuple[float, float, float, float], truth: Rotation) -> float:
    w, x, y, z = est_wxyz
    return float((truth.inv() * Rotation.from_quat([x, y, z, w])).magnitude())


def test_hamilton_and_prefix_products_agree_with_scipy() -> None:
    rng = np.random.default_rng(1)
    r = Rotation.random(37, random_state=rng)
    q = r.as_quat().T
    prod = hamilton(q[:, :-1], q[:, 1:])
    ref = (r[:-1] * r[1:]).as_quat()
    assert np.allclose(np.abs(np.einsum("ij,ji->i", ref, prod)), 1.0, atol=1e-12)
    p = _prefix_products(q)
    acc = r[0]
    for k in range(1, 37):
        acc = acc * r[k]
        assert abs(abs(float(acc.as_quat() @ p[:, k])) - 1.0) < 1e-12


def test_quat_exp_agrees_with_scipy_rotvec() -> None:
    rng = np.random.default_rng(6)
    rv = np.vstack([rng.normal(0.0, 1.0, (20, 3)), rng.normal(0.0, 1e-6, (5, 3)), np.zeros((1, 3)),
                    [[math.pi, 0.0, 0.0]], rng.normal(0.0, 2e-4, (5, 3))])
    ref = Rotation.from_rotvec(rv).as_quat()
    got = quat_exp(rv).T
    assert np.allclose(np.abs(np.einsum("ij,ij->i", ref, got)), 1.0, atol=1e-14)
    assert np.allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-15)


def test_noiseless_spin_and_coning_integrates_to_well_below_sigma() -> None:
    rng = np.random.default_rng(2)
    t = _times(6.0, rng)
    q_true, w = _truth(t)
    est = AttitudeEstimator(history_s=10.0)
    est.reset(0.0, _wxyz(Q_LOAD))
    _feed(est, t, w, rng)
    worst = 0.0
    for k in range(0, t.size, 97):
        e = est.attitude_at(float(t[k]))
        assert e is not None and e.t_s == t[k]
        worst = max(worst, _angle_error(e.q_wxyz, q_true[k]))
    assert worst < 1e-5  # integration error: the trapezoid's, far below any sigma
    last = est.latest()
    assert last is not None and last.sigma_rad > ErrorModel().loading_sigma_rad


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_with_the_modelled_errors_the_estimate_stays_within_its_sigma(seed: int) -> None:
    """Every error source the model states, drawn at its 1 sigma: loading, noise, residual bias,
    scale factor. The error (an angle: up to sqrt(3) sigma-per-axis at 1 sigma) stays within 3 sigma."""
    rng = np.random.default_rng(seed)
    model = ErrorModel()
    t = _times(8.0, rng)
    q_true, w = _truth(t)
    n = model.noise_density_radps_rthz
    sample_sigma = n * math.sqrt(ODR_HZ / 2.0)  # the sim's IMU model: the density over ODR/2
    bias = rng.normal(0.0, n / math.sqrt(model.calibration_s), 3)
    scale = 1.0 + rng.normal(0.0, model.sensitivity_tolerance, 3)
    w_meas = w * scale + bias + rng.normal(0.0, sample_sigma, w.shape)
    load_err = Rotation.from_rotvec(rng.normal(0.0, model.loading_sigma_rad, 3))
    est = AttitudeEstimator(model, history_s=10.0)
    est.reset(0.0, _wxyz(Q_LOAD * load_err))  # the loader put the bot slightly off the plan
    _feed(est, t, w_meas, rng)
    ratios = []
    for k in range(0, t.size, 211):
        e = est.attitude_at(float(t[k]))
        assert e is not None
        ratios.append(_angle_error(e.q_wxyz, q_true[k]) / (math.sqrt(3.0) * e.sigma_rad))
    assert max(ratios) < 3.0, max(ratios)
    last = est.latest()
    assert last is not None
    terms = model.terms(last.t_s, last.turned_rad)
    assert float(terms["scale_factor"]) > float(terms["random_walk"])  # 1 % of ~75 rad turned dominates


def test_a_reset_without_loading_attitude_gives_no_estimate() -> None:
    est = AttitudeEstimator()
    est.reset(1.0, None)
    est.update(np.array([1.001, 1.002]), np.zeros((2, 3)))
    assert est.latest() is None and est.attitude_at(1.001) is None and not est.valid
    assert est.counters["resets_without_attitude"] == 1
    est.reset(2.0, (1.0, 0.0, 0.0, 0.0))  # the next calibration with a plan's attitude
    est.update(np.array([2.001]), np.zeros((1, 3)))
    e = est.latest()
    assert e is not None and e.q_wxyz == (1.0, 0.0, 0.0, 0.0)


def test_reset_refuses_a_non_unit_quaternion_and_leaves_no_estimate() -> None:
    est = AttitudeEstimator()
    est.reset(0.0, (1.0, 0.0, 0.0, 0.0))
    with pytest.raises(AttitudeError):
        est.reset(1.0, (0.9, 0.0, 0.0, 0.0))
    assert est.latest() is None


def test_queries_before_the_reset_after_the_last_sample_or_out_of_history_are_none() -> None:
    est = AttitudeEstimator(history_s=0.5)
    est.reset(10.0, (1.0, 0.0, 0.0, 0.0))
    t = 10.0 + np.arange(1, 3321) / ODR_HZ
    est.update(t, np.tile([0.0, 0.0, 1.0], (t.size, 1)))
    assert est.attitude_at(9.0) is None
    assert est.attitude_at(float(t[-1]) + 0.01) is None
    assert est.attitude_at(10.2) is None  # older than history_s
    e = est.attitude_at(float(t[-1]))
    assert e is not None and abs(e.turned_rad - (t[-1] - 10.0)) < 1e-9


def test_old_samples_are_skipped_and_a_bad_rate_is_held() -> None:
    est = AttitudeEstimator()
    est.reset(0.0, (1.0, 0.0, 0.0, 0.0))
    t = np.arange(1, 11) / ODR_HZ
    w = np.tile([0.0, 0.0, 2.0], (10, 1))
    w[4] = np.nan
    est.update(t, w)
    est.update(t[:5], w[:5])  # a block already taken changes nothing
    e = est.latest()
    assert e is not None and est.counters["held_samples"] == 1 and est.counters["samples"] == 10
    assert abs(e.turned_rad - 2.0 * t[-1]) < 1e-9
    with pytest.raises(AttitudeError):
        est.update(np.array([1.0]), np.zeros((2, 3)))


def test_a_clipped_rate_ends_the_estimate_but_not_the_frames_before_it() -> None:
    est = AttitudeEstimator()
    est.reset(0.0, (1.0, 0.0, 0.0, 0.0))
    t = np.arange(1, 21) / ODR_HZ
    w = np.tile([0.0, 0.0, 3.0], (20, 1))
    w[12, 0] = math.radians(2000.0)  # at full scale: the tumble of an impact
    est.update(t, w)
    est.update(t[:5] + 1.0, w[:5] * 0.0)  # nothing after it counts until the next reset
    assert est.attitude_at(float(t[11])) is not None
    assert est.attitude_at(float(t[12])) is None and est.latest() is None
    assert est.clipped_at_s == t[12]
    est.reset(2.0, (1.0, 0.0, 0.0, 0.0))
    est.update(np.array([2.001]), np.zeros((1, 3)))
    assert est.latest() is not None
