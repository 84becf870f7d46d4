"""`sim` rangefinder: the truth from the world's `/sim/ray_cast` (speer_msgs/RayCast) along the
sensor head's beam, plus the SF11's noise, limits and fault knobs (parameters this backend declares:
`ray_cast_service`, `noise_m`, `seed`, `fault_dropout`, `fault_lost_signal`, `fault_garbage`,
`fault_offset_m`)."""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from speer_common.backend import NoOpLifecycle
from speer_common.errors import BackendError
from speer_common.params import ParamSpec, declare
from speer_common.sensor_head import SensorHead
from speer_launcher.drivers.sf11.backends import REGISTRY, RangefinderBackend
from speer_launcher.drivers.sf11.parser import (
    MAX_RANGE_M,
    MIN_RANGE_M,
    BadFrame,
    Event,
    LostSignal,
    OutOfRange,
    Reading,
)

# a cast unanswered this many reading periods (5 s at 20 Hz) is taken as lost and asked again. Not
# sooner: a world that is only slow (its first casts, a loaded machine at 2x) answers late, and
# asking again each second flooded its service (thousands of casts queued, every answer stale)
LOST_CAST_PERIODS = 100

SIM_SPECS = (
    ParamSpec("ray_cast_service", "/sim/ray_cast", "sim: the world's speer_msgs/RayCast service", read_only=True),
    ParamSpec("noise_m", 0.1, "sim: 1-sigma range noise, m", min_value=0.0, max_value=5.0, read_only=True),
    ParamSpec("seed", 0, "sim: noise seed", min_value=0, max_value=2**31 - 1, read_only=True),
    ParamSpec("fault_dropout", 0.0, "sim: share of readings that never arrive", min_value=0.0, max_value=1.0),
    ParamSpec("fault_lost_signal", 0.0, "sim: share reported as lost signal", min_value=0.0, max_value=1.0),
    ParamSpec("fault_garbage", 0.0, "sim: share arriving corrupt", min_value=0.0, max_value=1.0),
    ParamSpec("fault_offset_m", 0.0, "sim: offset added to every range, m", min_value=-10.0, max_value=10.0),
)


@dataclass
class SimFaults:
    """Fault knobs of the sim rangefinder (ros2_control mock-hardware style)."""

    dropout: float = 0.0  # share of readings that never arrive
    lost_signal: float = 0.0  # share reported as the device's lost-signal value
    garbage: float = 0.0  # share arriving as a corrupt line
    offset_m: float = 0.0  # added to every range


class SimRangefinder(NoOpLifecycle):
    """Truth from the world's `sim/ray_cast` along the beam of the sensor head, plus the SF11's
    noise (Gaussian sigma_m, 1 cm quantisation), its range limits (no return within max: lost
    signal 130.00) and fault knobs. `cast(origin, direction, deliver)` is the node's asynchronous
    ray-cast call: it calls deliver(range_m or None) when the world answers. An answer to a cast
    made before the latest point() is dropped (`stale`): the world answered for the old beam."""

    can_point = True

    def __init__(
        self,
        head: SensorHead,
        cast: Callable[[np.ndarray, np.ndarray, Callable[[float | None], None]], bool],
        rate_hz: float = 20.0,
        sigma_m: float = 0.1,
        seed: int = 0,
        faults: SimFaults | None = None,
        min_range_m: float = MIN_RANGE_M,
        max_range_m: float = MAX_RANGE_M,
    ) -> None:
        self.head, self.cast = head, cast
        self.period_s = 1.0 / rate_hz
        self.sigma_m = sigma_m
        self.rng = np.random.default_rng(seed)
        self.faults = faults or SimFaults()
        self.min_range_m, self.max_range_m = min_range_m, max_range_m
        self.pan_rad, self.tilt_rad = head.survey_pan_rad, head.survey_tilt_rad
        self._true_pointing = (self.pan_rad, self.tilt_rad)
        self._pointing_id = 0  # which pointing a cast in flight belongs to
        self._pending = False
        self._cast_id = 0  # the cast in flight: an answer to an older one is dropped
        self._asked_s = -math.inf
        self._next_s = -math.inf
        self._events: list[Event] = []
        self._lock = threading.Lock()  # the world answers on an executor thread
        self.no_world = 0
        self.stale = 0  # answers for a beam the head has since left (dropped)
        self.lost_casts = 0  # casts the world never answered within LOST_CAST_PERIODS periods

    def counters(self) -> dict[str, int]:
        return {"world_unavailable": self.no_world, "stale_beam": self.stale, "lost_casts": self.lost_casts}

    def point(self, pan_rad: float, tilt_rad: float) -> None:
        """The pan-tilt goes to (pan, tilt) and lands within its encoders' sigma of it."""
        (plo, phi), (tlo, thi) = self.head.pan_limits_rad, self.head.tilt_limits_rad
        if not (plo <= pan_rad <= phi and tlo <= tilt_rad <= thi):
            raise BackendError(f"pointing ({pan_rad:.4f}, {tilt_rad:.4f}) rad outside the head's limits",
                               retriable=False)
        s = self.head.pointing_sigma_rad
        true_pointing = (pan_rad + float(self.rng.normal(0.0, s)), tilt_rad + float(self.rng.normal(0.0, s)))
        with self._lock:
            self.pan_rad, self.tilt_rad = pan_rad, tilt_rad
            self._true_pointing = true_pointing
            self._pointing_id += 1
            self._events.clear()  # a reading along the old beam is not a reading of the new one

    def poll(self, now_s: float) -> list[Event]:
        if self._pending and now_s - self._asked_s > LOST_CAST_PERIODS * self.period_s:
            # a request (or its answer) lost on the way: ask again, or the unit would fall silent
            # for good (a real SF11 streams on; one lost line is one reading less)
            with self._lock:
                self._pending = False
            self.lost_casts += 1
        if not self._pending and now_s >= self._next_s:
            self._next_s = max(self._next_s + self.period_s, now_s)
            with self._lock:
                (pan, tilt), pointing_id = self._true_pointing, self._pointing_id
                self._cast_id += 1
                cast_id = self._cast_id
            o, d = self.head.rangefinder_origin(pan, tilt), self.head.rangefinder_direction(pan, tilt)
            self._asked_s = now_s
            self._pending = self.cast(o, d, lambda r: self._deliver(r, pointing_id, cast_id))
            if not self._pending:
                self.no_world += 1
        with self._lock:
            out, self._events = self._events, []
        return out

    def _deliver(self, true_range_m: float | None, pointing_id: int, cast_id: int = 0) -> None:
        with self._lock:
            if cast_id and cast_id != self._cast_id:  # given up on: its successor is in flight
                self.stale += 1
                return
        ev = self._reading(true_range_m)
        with self._lock:
            self._pending = False
            if pointing_id != self._pointing_id:  # cast before the last point(): the old beam's answer
                self.stale += 1
            elif ev is not None:
                self._events.append(ev)

    def _reading(self, true_range_m: float | None) -> Event | None:
        """What the SF11 reports for a true range (None: the reading never arrives)."""
        f, u = self.faults, float(self.rng.uniform())
        if u < f.dropout:
            return None
        if u < f.dropout + f.garbage:
            return BadFrame("not a reading", b"9\x8f.3")
        if u < f.dropout + f.garbage + f.lost_signal or true_range_m is None or not math.isfinite(true_range_m):
            return LostSignal(130.0)
        r = round(true_range_m + f.offset_m + float(self.rng.normal(0.0, self.sigma_m)), 2)
        if r > self.max_range_m:
            return LostSignal(130.0)
        if r < self.min_range_m:
            return OutOfRange(r)
        return Reading(r)


class RayCaster:
    """The node's asynchronous call of the world's ray cast: cast(origin, direction, deliver) asks,
    deliver(range_m or None) runs when the world answers; False when the world is not there."""

    def __init__(self, node: Any, service: str, max_range_m: float) -> None:
        from speer_msgs.srv import RayCast

        self._RayCast = RayCast
        self.client = node.create_client(RayCast, service)
        self.max_range_m = max_range_m

    def __call__(self, origin: np.ndarray, direction: np.ndarray, deliver: Callable[[float | None], None]) -> bool:
        if not self.client.service_is_ready():
            return False
        req = self._RayCast.Request(frame_id="launcher", max_range_m=self.max_range_m + 10.0)
        req.origin.x, req.origin.y, req.origin.z = (float(v) for v in origin)
        req.direction.x, req.direction.y, req.direction.z = (float(v) for v in direction)
        fut = self.client.call_async(req)
        fut.add_done_callback(lambda f: deliver(f.result().range_m if f.result() and f.result().hit else None))
        return True


@REGISTRY.register("sim")
def _sim(*, node: Any, head: SensorHead, rate_hz: float, min_range_m: float, max_range_m: float,
         **_: Any) -> RangefinderBackend:
    k = declare(node, SIM_SPECS)
    faults = SimFaults(float(k["fault_dropout"]), float(k["fault_lost_signal"]), float(k["fault_garbage"]),
                       float(k["fault_offset_m"]))
    cast = RayCaster(node, str(k["ray_cast_service"]), max_range_m)
    return SimRangefinder(head, cast, rate_hz, float(k["noise_m"]), int(k["seed"]), faults, min_range_m, max_range_m)
