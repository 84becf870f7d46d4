"""The camera's look phase on a spinning bot (speer_bot/flight/capture_phase.py): the delay in the
next turn to the boresight's closest approach to the look direction, against scipy's rotation of
the same constant body rate; nothing to wait for without spin or attitude."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from speer_bot.flight.capture_phase import NADIR, SAMPLES_PER_TURN, delay_to_look, look_direction

BORE = np.array([0.0, 0.0, -1.0])


def _wxyz(r: Rotation) -> list[float]:
    x, y, z, w = r.as_quat()
    return [float(w), float(x), float(y), float(z)]


@pytest.mark.parametrize("look_name", ["nadir", "forward", "across"])
@pytest.mark.parametrize("seed", range(6))
def test_the_delay_is_the_turns_closest_approach_to_the_look(seed: int, look_name: str) -> None:
    look = np.array(look_direction(look_name if look_name != "across" else "forward", 55.0 if look_name == "across"
                                   else 70.0, -90.0 if look_name == "across" else 0.0))
    rng = np.random.default_rng(seed)
    q0 = Rotation.random(random_state=seed)
    # the wheels' spin about a body axis tilted from the boresight (the coning angle)
    w = rng.normal(size=3)
    w *= rng.uniform(4.0, 30.0) / np.linalg.norm(w)
    ph = delay_to_look(_wxyz(q0), w, BORE, look)
    assert ph is not None
    period = 2 * math.pi / float(np.linalg.norm(w))
    assert 0.0 <= ph.delay_s < period
    tau = np.linspace(0.0, period, 4000)
    d = (q0 * Rotation.from_rotvec(np.outer(tau, w))).apply(BORE)
    best = float(np.max(d @ look))
    # the grid's step is 5 deg of spin: the chosen phase is within it of the true closest approach
    assert ph.cos_angle <= best + 1e-12 and ph.cos_angle >= best - (2 * math.pi / SAMPLES_PER_TURN) ** 2
    d_at = (q0 * Rotation.from_rotvec(ph.delay_s * w)).apply(BORE)
    assert float(d_at @ look) == pytest.approx(ph.cos_angle, abs=1e-9)


def test_the_look_names() -> None:
    """forward looks down the launch azimuth (+x, REP 103) at the depression below the horizon."""
    assert look_direction("nadir") == NADIR and look_direction("none") is None
    fx, fy, fz = look_direction("forward", 70.0)  # type: ignore[misc]
    assert fx == pytest.approx(math.cos(math.radians(70.0))) and fy == 0.0 and fz == pytest.approx(-math.sin(
        math.radians(70.0)))
    assert look_direction("forward", 90.0) == pytest.approx(NADIR)
    rx, ry, rz = look_direction("forward", 60.0, -90.0)  # type: ignore[misc]
    assert rx == pytest.approx(0.0, abs=1e-12) and ry == pytest.approx(-0.5) and rz == pytest.approx(
        -math.sin(math.radians(60.0)))  # to the right of the launch azimuth (REP 103: -y)
    with pytest.raises(ValueError, match="azimuth"):
        look_direction("forward", 60.0, 200.0)
    with pytest.raises(ValueError, match="not one of"):
        look_direction("sideways")
    with pytest.raises(ValueError, match=r"outside 0\.\.90"):
        look_direction("forward", 95.0)


def test_a_horizon_shorter_than_the_turn_is_kept() -> None:
    w = np.array([0.0, 3.0, 0.0])  # 2.1 s a turn
    ph = delay_to_look([1.0, 0.0, 0.0, 0.0], w, [1.0, 0.0, 0.0], horizon_s=0.25)
    assert ph is not None and ph.delay_s < 0.25


@pytest.mark.parametrize("q, w", [
    ([1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.5]),  # barely turning: take the frame now
    ([math.nan, 0.0, 0.0, 0.0], [0.0, 0.0, 10.0]),  # no attitude
    ([1.0, 0.0, 0.0, 0.0], [math.nan, 0.0, 10.0]),  # no rate yet
    ([1.0, 0.0, 0.0], [0.0, 0.0, 10.0]),  # not a quaternion
])
def test_nothing_to_wait_for(q: list[float], w: list[float]) -> None:
    assert delay_to_look(q, w, BORE) is None
