"""When to open the camera on a spinning bot: the instant in the next turn its boresight is nearest
a look direction (pure numpy: the bot's install has no scipy).

Why: the bot spins at several rad/s about its thrust axis, so the camera's boresight sweeps a cone.
A frame taken on a fixed timer looks wherever the spin put it (the sky, a shadowed wall, the floor
at a random azimuth) and no two frames of a descent overlap; the launcher's motion stereo needs
frames that look the same way from points along the trajectory. The body rate is constant between
the wheels' release and the burn (the flight core's model), so the boresight over the next turn is
q(t + tau) b = q(t) exp(omega tau) b, sampled on a grid of the turn and the best sample taken.

Inputs: the attitude now (body -> launch frame, w x y z, speer_bot/flight/attitude.py), the bias-
corrected body rate (rad/s), the camera's boresight in body axes, the look direction in the launch
frame. Output: the delay (s) and the cosine of the angle then; None when there is nothing to wait
for (no spin, no valid attitude).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from speer_bot.flight.attitude import FloatArray, hamilton, quat_exp

NADIR = (0.0, 0.0, -1.0)
LOOK_NAMES = ("nadir", "forward", "none")  # forward: depression_deg below the horizon, azimuth_deg off the launch
MIN_SPIN_RADPS = 1.0  # slower than this, the boresight barely moves within a frame period: take it now
SAMPLES_PER_TURN = 72  # 5 deg of spin between samples


def look_direction(name: str, depression_deg: float = 70.0,
                   azimuth_deg: float = 0.0) -> tuple[float, float, float] | None:
    """The launch-frame look of a camera_look name: nadir; forward (depression_deg below the horizon,
    azimuth_deg from the launch azimuth, REP 103 counter-clockwise: 0 toward the floor down-range,
    where a pit's lit floor and the target are while the near wall shades the floor below the bot;
    +-90 across the coast, where frames along the trajectory have parallax); none (frames on the
    timer alone). ValueError for another name, a depression outside 0..90 or an azimuth outside
    -180..180 deg."""
    if name == "none":
        return None
    if name == "nadir":
        return NADIR
    if name != "forward":
        raise ValueError(f"camera_look {name!r} is not one of {', '.join(LOOK_NAMES)}")
    if not 0.0 <= depression_deg <= 90.0:
        raise ValueError(f"camera_look_depression_deg {depression_deg} outside 0..90")
    if not -180.0 <= azimuth_deg <= 180.0:
        raise ValueError(f"camera_look_azimuth_deg {azimuth_deg} outside -180..180")
    d, a = math.radians(depression_deg), math.radians(azimuth_deg)
    return (math.cos(d) * math.cos(a), math.cos(d) * math.sin(a), -math.sin(d))


@dataclass(frozen=True)
class LookPhase:
    delay_s: float
    cos_angle: float  # between the boresight at the delay and the look direction


def delay_to_look(q_wxyz: Sequence[float] | FloatArray, omega_radps: Sequence[float] | FloatArray,
                  boresight_body: Sequence[float] | FloatArray, look: Sequence[float] | FloatArray = NADIR,
                  horizon_s: float = math.inf) -> LookPhase | None:
    """The delay within one turn (and within horizon_s) to the boresight's closest approach to
    `look`; None without a finite attitude and rate, or below MIN_SPIN_RADPS."""
    q = np.asarray(q_wxyz, dtype=float)
    w = np.asarray(omega_radps, dtype=float)
    b = np.asarray(boresight_body, dtype=float)
    lk = np.asarray(look, dtype=float)
    if q.shape != (4,) or w.shape != (3,) or b.shape != (3,) or lk.shape != (3,):
        return None
    if not (np.isfinite(q).all() and np.isfinite(w).all() and np.isfinite(b).all() and np.isfinite(lk).all()):
        return None
    rate = float(np.linalg.norm(w))
    nb, nl = float(np.linalg.norm(b)), float(np.linalg.norm(lk))
    if rate < MIN_SPIN_RADPS or nb == 0.0 or nl == 0.0 or not horizon_s > 0.0:
        return None
    span = min(2.0 * math.pi / rate, float(horizon_s))
    tau = np.linspace(0.0, span, SAMPLES_PER_TURN, endpoint=False)
    q_xyzw = np.array([q[1], q[2], q[3], q[0]]) / float(np.linalg.norm(q))
    qs = hamilton(q_xyzw[:, None], quat_exp(w[None, :] * tau[:, None]))  # (4, N) body -> launch
    # rotate b by each quaternion: v' = v + 2 w (u x v) + 2 u x (u x v), u the vector part
    u, s = qs[:3].T, qs[3][:, None]
    uv = np.cross(u, b / nb)
    d = b / nb + 2.0 * s * uv + 2.0 * np.cross(u, uv)
    c = d @ (lk / nl)
    k = int(np.argmax(c))
    return LookPhase(float(tau[k]), float(c[k]))
