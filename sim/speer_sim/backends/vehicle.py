"""`sim` rover and loader for the sequencer: the world takes the rover's heading
(EVENT_SET_AZIMUTH, terrain frame) and the bot's loading attitude (EVENT_LOAD_ATTITUDE, x y z w)
at their stamps. The rover reports its heading: the world's (/sim/launcher_joints rover_heading,
every report) until it is commanded, then the one commanded, as a rover keeps its heading while the
launcher's software restarts."""

from __future__ import annotations

from typing import Any

from speer_launcher.mission.vehicle import LOADERS, ROVERS, Loader, Rover
from speer_sim.backends.events import EventSender
from speer_sim.backends.world_state import WorldJoints


class SimRover:
    can_turn = True

    def __init__(self, node: Any) -> None:
        self.events = EventSender(node)
        self._heading_rad: float | None = None
        self._commanded = False
        self.world = WorldJoints(node, self._adopt, every=True)

    def _adopt(self, joints: dict[str, tuple[float, float]]) -> None:
        # the rover's own report, each one the newest, until this launcher commands a turn (that
        # command is newer than any report still on its way)
        if not self._commanded and "rover_heading" in joints:
            self._heading_rad = joints["rover_heading"][0]

    def turn_to(self, heading_rad: float) -> None:
        self._commanded = True
        self._heading_rad = float(heading_rad)
        self.events.send(self.events.types.EVENT_SET_AZIMUTH, [heading_rad])

    def heading_rad(self) -> float | None:
        return self._heading_rad


class SimLoader:
    sets_attitude = True

    def __init__(self, node: Any) -> None:
        self.events = EventSender(node)

    def load(self, q_wxyz: tuple[float, float, float, float]) -> None:
        w, x, y, z = q_wxyz
        self.events.send(self.events.types.EVENT_LOAD_ATTITUDE, [x, y, z, w])


@ROVERS.register("sim")
def _sim_rover(*, node: Any, **_: Any) -> Rover:
    return SimRover(node)


@LOADERS.register("sim")
def _sim_loader(*, node: Any, **_: Any) -> Loader:
    return SimLoader(node)
