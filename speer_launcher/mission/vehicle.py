"""What the sequencer asks of the vehicle around the launcher: turning the rover toward a site off
the launch plane, and setting the bot's loading attitude in the wheels.

Neither is automated on the prototype (`none`: the operator turns the rover when told by how much,
the loader and the latch timing set the attitude mechanically); speer_sim registers `sim` backends
that command its world. A backend never moves anything when it is created.
"""

from __future__ import annotations

from typing import Any, Protocol

from speer_common.backend import BackendRegistry


class Rover(Protocol):
    can_turn: bool

    def turn_to(self, heading_rad: float) -> None:
        """Command the rover's heading (terrain frame, rad); returns at once (no heading feedback)."""

    def heading_rad(self) -> float | None:
        """The heading the rover stands at (terrain frame, rad), None when it cannot say: a launcher
        restarted on a rover it had turned must not take the configured start heading for it."""


class Loader(Protocol):
    sets_attitude: bool

    def load(self, q_wxyz: tuple[float, float, float, float]) -> None:
        """Put the bot in the wheels in this attitude (launcher frame quaternion, scalar first)."""


ROVERS: BackendRegistry[Rover] = BackendRegistry("rover")
LOADERS: BackendRegistry[Loader] = BackendRegistry("loader")


class NoRover:
    can_turn = False

    def turn_to(self, heading_rad: float) -> None:
        raise RuntimeError("rover_backend none cannot turn the rover")

    def heading_rad(self) -> float | None:
        return None  # never turned by the launcher: the configured heading stands


class MechanicalLoader:
    sets_attitude = False

    def load(self, q_wxyz: tuple[float, float, float, float]) -> None:
        pass  # the loader and the latch timing set it; nothing to command


@ROVERS.register("none")
def _no_rover(**_: Any) -> Rover:
    return NoRover()


@LOADERS.register("none")
def _mechanical_loader(**_: Any) -> Loader:
    return MechanicalLoader()
