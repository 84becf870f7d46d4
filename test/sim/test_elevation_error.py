"""The tube's elevation error in the world: the servo lands within its repeatability of the
command, off by its horn's offset (truth.aim); the bot held in the tube turns with it, so its
accelerometer at rest reads the tube's true elevation and it leaves the tube along it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from speer_common.validation import FieldError
from speer_sim.dynamics.rigid_body import quat_conj, quat_rotate
from speer_sim.world import scenario, truth
from speer_sim.world.world import SimWorld

THETA = math.radians(20.0)
Q_LOAD = np.array([math.cos(0.4), 0.0, math.sin(0.4), 0.0])  # a loading attitude, launch frame (w x y z)


def _loaded(offset_deg: float, noise: bool, seed: int = 7) -> SimWorld:
    sc = scenario.load("test_pit_40m")
    t = truth.from_mapping({"aim": {"elevation_offset_deg": offset_deg}})
    w = SimWorld(sc, seed=seed, truth=t, noise=noise)
    w.set_elevation(THETA)
    w.load_attitude(Q_LOAD)
    w.advance(0.5)
    return w


def _elevation_from_accel(w: SimWorld) -> float:
    """What the bot at rest measures: the tube's axis in its body (fixed by the loader, relative to
    the tube at its commanded elevation) against the up its accelerometer reads."""
    f, _w = w.imu()
    u_launch = np.array([math.cos(THETA), 0.0, math.sin(THETA)])
    u_body = quat_rotate(quat_conj(Q_LOAD[None, :]), u_launch[None, :])[0]
    return math.asin(float(u_body @ (f / np.linalg.norm(f))))


def test_a_horn_offset_raises_the_tube_the_bot_in_it_and_its_exit() -> None:
    w = _loaded(0.5, noise=False)
    assert w.elevation_error_rad == pytest.approx(math.radians(0.5), abs=1e-15)
    assert _elevation_from_accel(w) == pytest.approx(THETA + math.radians(0.5), abs=1e-9)
    w.set_preload(0.06)
    w.release(w.t_s + 0.01)
    w.advance(w.t_s + 0.2)
    assert w.record is not None and w.record.launch_angle_rad == pytest.approx(THETA + math.radians(0.5), abs=1e-15)
    v = w.record.exit_velocity_launch_mps
    assert math.atan2(v[2], v[0]) == pytest.approx(THETA + math.radians(0.5), abs=1e-12)
    # the truth's exit attitude is the loading attitude turned with the tube, 0.5 deg about -y
    q = w.record.exit_attitude_launch
    rel = quat_rotate(q[None, :], quat_rotate(quat_conj(Q_LOAD[None, :]), np.array([[1.0, 0.0, 0.0]])))[0]
    assert math.atan2(rel[2], rel[0]) == pytest.approx(math.radians(0.5), abs=1e-12)


def test_an_exact_servo_reads_the_command() -> None:
    w = _loaded(0.0, noise=False)
    assert w.elevation_error_rad == 0.0 and _elevation_from_accel(w) == pytest.approx(THETA, abs=1e-9)


def test_the_repeatability_is_drawn_per_move_on_its_own_stream() -> None:
    a = _loaded(0.0, noise=True)
    e1 = a.elevation_error_rad
    a.set_elevation(THETA)
    a.advance(1.0)
    sigma = math.radians(a.sc.noise.launch_angle_deg)
    assert e1 != a.elevation_error_rad and max(abs(e1), abs(a.elevation_error_rad)) < 5 * sigma
    # the bot turned with the second move too: its accelerometer follows the tube
    assert _elevation_from_accel(a) == pytest.approx(THETA + a.elevation_error_rad, abs=1e-9)
    # the other draws are those of a world whose servo is exact
    sc = a.sc
    exact = SimWorld(replace(sc, noise=replace(sc.noise, launch_angle_deg=0.0)), seed=7)
    assert exact._loss_scale == a._loss_scale and np.array_equal(exact._slips, a._slips)


@pytest.mark.parametrize("aim, words", [
    ({"elevation_offset_deg": 12.0}, "beyond a servo horn"),
    ({"offset": 1.0}, "unknown field"),
    ({"elevation_offset_deg": "high"}, "truth.aim.elevation_offset_deg"),
])
def test_a_bad_aim_truth_is_refused_naming_the_field(aim: dict, words: str) -> None:
    with pytest.raises(FieldError, match=words):
        truth.from_mapping({"aim": aim})
