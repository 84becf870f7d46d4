"""What the preload controller needs from a Tic, whatever carries it (serial line or sim).

Every call may raise BackendError (retriable: the line hiccuped or the device went away and a
reconnect may help). Configure opens without motion; activation (energize) is the controller's
decision, made only on a goal or a service call.
"""

from __future__ import annotations

from typing import Protocol

from speer_launcher.drivers.tic.protocol import TicStatus


class TicDevice(Protocol):
    max_speed_units: int  # the max speed last set, Tic units (plausibility check of replies)

    def configure(self) -> None:
        """Open the device and check it answers; no motion."""

    def close(self) -> None:
        """Release the device (the Tic keeps doing what it was told; its timeout stops it)."""

    def read_status(self) -> TicStatus:
        """Operation state, flags, errors, position, velocity (and encoder, if fitted)."""

    def energize(self) -> None: ...

    def deenergize(self) -> None: ...

    def exit_safe_start(self) -> None: ...

    def reset_command_timeout(self) -> None:
        """The keepalive: must come more often than the Tic's command timeout (1000 ms)."""

    def clear_driver_error(self) -> None: ...

    def set_target_position(self, microsteps: int) -> None: ...

    def halt_and_hold(self) -> None: ...

    def halt_and_set_position(self, microsteps: int) -> None: ...

    def go_home(self, forward: bool) -> None: ...

    def set_max_speed(self, steps_per_s: float) -> None: ...

    def set_max_accel(self, steps_per_s2: float) -> None: ...
