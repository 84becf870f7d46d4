"""The flight from the IMU (analysis/reconstruct.py) against a flight with a closed form: a bot
spinning about its thrust axis (so the thrust keeps one direction in the launch frame), free fall,
a constant-thrust burn, then the floor. Offsets and biases the reconstruction must remove are in
the samples; what it cannot support it refuses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from speer_sim.analysis import reconstruct as rc

G = 1.62
ODR = 1660.0
V0, THETA = 4.2, math.radians(20.0)
T_IGN, BURN, ACC = 5.0, 1.5, 4.0  # s after the exit, s, m/s^2 of thrust
T_TD = 7.3
SPIN = np.array([0.3, -0.2, 25.0])  # rad/s body: mostly about the thrust axis, as the wheels give it
GYRO_BIAS = np.array([0.01, -0.02, 0.005])
OFFSET = np.array([0.12, -0.3, 0.2])  # m/s^2 body: the spin's centripetal at the IMU's place plus the chip's


def _flight(spin: np.ndarray = SPIN, exit_t: float = 10.0, vacuum: bool = True) -> tuple:
    q0 = Rotation.from_euler("xyz", [0.4, -1.1, 0.7])
    t = exit_t - 0.2 + np.arange(int((T_TD + 0.5) * ODR)) / ODR
    tau = t - exit_t
    att = q0 * Rotation.from_rotvec(np.outer(np.clip(tau, 0.0, None), spin))  # constant body rate
    thrusting = (tau >= T_IGN) & (tau < T_IGN + BURN)
    f_b = np.where(thrusting[:, None], [0.0, 0.0, ACC], 0.0) + (OFFSET if vacuum else 0.0)
    on_floor = tau >= T_TD
    f_b[on_floor] += att[on_floor].inv().apply([0.0, 0.0, G])
    g = np.where((tau >= 0.0)[:, None], spin, 0.0) + GYRO_BIAS
    x, y, z, w = q0.as_quat()
    start = rc.Start(exit_t, V0, 0.02, "test", THETA, (w, x, y, z), G, GYRO_BIAS, vacuum, exit_t + T_IGN, BURN)
    return start, t, f_b, g, att


def _truth(start: rc.Start, tau: float, att: Rotation) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity at tau from the exit, by hand: the thrust along body z, which stays
    fixed in the launch frame only for a spin about body z (the first rotation gives it)."""
    u = np.array([math.cos(THETA), 0.0, math.sin(THETA)])
    gv = np.array([0.0, 0.0, -G])
    axis = att.apply([0.0, 0.0, 1.0])
    s = min(max(tau - T_IGN, 0.0), BURN)
    v = V0 * u + gv * tau + ACC * s * axis
    p = V0 * u * tau + 0.5 * gv * tau**2 + ACC * axis * (0.5 * s * s + s * max(tau - T_IGN - BURN, 0.0))
    return p, v


def test_a_spinning_bots_flight_is_recovered_to_the_touchdown() -> None:
    spin = np.array([0.0, 0.0, 25.0])
    start, t, a, g, att = _flight(spin)
    fl = rc.reconstruct(start, t, a, g)
    j = fl.touchdown_index
    assert j is not None
    tau = float(fl.t_s[j])
    assert T_TD - 2.0 / ODR < tau < T_TD  # the last sample before the floor holds the bot
    k = int(np.searchsorted(t - start.exit_t_s, tau))
    p, v = _truth(start, tau, att[k])
    assert np.allclose(fl.accel_offset_mps2, OFFSET, atol=1e-9)
    assert np.linalg.norm(fl.position_m[j] - p) < 0.01 and np.linalg.norm(fl.velocity_mps[j] - v) < 0.005
    sig_p, sig_v = rc.touchdown_sigma(start, fl)
    # the exit speed's 0.02 m/s alone moves the touchdown 0.02 * tau along the launch direction
    assert sig_p[0] >= 0.02 * tau * math.cos(THETA) * 0.99 and 0 < sig_v < 0.1


def test_an_attitude_that_nutates_is_followed_through_the_burn() -> None:
    """With rates off the spin axis the thrust direction turns: integrated apart (fine steps of the
    same constant body rate) the burn's velocity change matches to a few mm/s."""
    start, t, a, g, att = _flight()
    fl = rc.reconstruct(start, t, a, g)
    j = fl.touchdown_index
    tau = t - start.exit_t_s
    burn = (tau >= T_IGN) & (tau < T_IGN + BURN)
    dv = np.trapezoid(att[burn].apply(np.tile([0.0, 0.0, ACC], (int(burn.sum()), 1))), tau[burn], axis=0)
    free = V0 * np.array([math.cos(THETA), 0.0, math.sin(THETA)]) + np.array([0.0, 0.0, -G]) * float(fl.t_s[j])
    assert np.linalg.norm(fl.velocity_mps[j] - (free + dv)) < 0.01


def test_in_air_nothing_is_removed_and_the_offset_is_a_stated_sigma() -> None:
    start, t, a, g, _att = _flight(np.array([0.0, 0.0, 25.0]), vacuum=False)
    fl = rc.reconstruct(start, t, a, g)
    assert np.all(fl.accel_offset_mps2 == 0.0) and any("not removed" in n for n in fl.notes)
    sig_air, _ = rc.touchdown_sigma(start, fl)
    start_vac = rc.Start(**{**start.__dict__, "vacuum": True})
    sig_vac, _ = rc.touchdown_sigma(start_vac, fl)
    # the offset along the spin axis does not average out over a spin: 1/2 sigma T^2 of it stays
    assert np.all(sig_air >= sig_vac)
    assert np.linalg.norm(sig_air) > 0.9 * 0.5 * rc.ZERO_G_OFFSET_MPS2 * T_TD**2


def test_samples_that_cannot_support_it_are_refused() -> None:
    start, t, a, g, _att = _flight()
    with pytest.raises(rc.ReconstructionError, match="no tube exit"):
        rc.reconstruct(rc.Start(**{**start.__dict__, "exit_t_s": math.nan}), t, a, g)
    with pytest.raises(rc.ReconstructionError, match="exit speed"):
        rc.reconstruct(rc.Start(**{**start.__dict__, "exit_speed_mps": math.nan}), t, a, g)
    cut = (t < start.exit_t_s + 2.0) | (t > start.exit_t_s + 2.1)  # 100 ms lost mid-coast
    with pytest.raises(rc.ReconstructionError, match="gap"):
        rc.reconstruct(start, t[cut], a[cut], g[cut])
    with pytest.raises(rc.ReconstructionError, match="too few"):
        rc.reconstruct(start, t[:360], a[:360], g[:360])
    bad = a.copy()
    bad[5000] = np.nan
    with pytest.raises(rc.ReconstructionError, match="non-finite"):
        rc.reconstruct(start, t, bad, g)
    with pytest.raises(rc.ReconstructionError, match="shapes"):
        rc.reconstruct(start, t, a[:, :2], g)


def test_a_recording_that_ends_in_flight_has_no_touchdown() -> None:
    start, t, a, g, _att = _flight()
    keep = t < start.exit_t_s + 6.0
    fl = rc.reconstruct(start, t[keep], a[keep], g[keep])
    assert fl.touchdown_index is None and any("no touchdown" in n for n in fl.notes)
    assert np.all(np.isnan(rc.touchdown_sigma(start, fl)[0]))
