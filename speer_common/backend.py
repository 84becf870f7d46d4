"""Backend pattern shared by every hardware-facing node.

Like a ros2_control hardware component: configure (open, no motion), activate, read/write,
deactivate. A node holds one backend chosen by its `backend` parameter from a registry, so the
same node runs on the `sim` world, a byte-exact emulator or the real device.
"""

from __future__ import annotations

from collections.abc import Callable
from enum import Enum
from typing import Any, Generic, Protocol, TypeVar, runtime_checkable

from speer_common.errors import UnknownBackendError


class BackendState(Enum):
    UNCONFIGURED = "unconfigured"
    INACTIVE = "inactive"
    ACTIVE = "active"
    FAILED = "failed"


@runtime_checkable
class Backend(Protocol):
    """Lifecycle every backend implements; device-specific read/write methods come on top."""

    def configure(self) -> None:
        """Open the device and check it answers; must not move anything. Raises BackendError."""

    def activate(self) -> None:
        """Enable outputs (energize, start streaming)."""

    def deactivate(self) -> None:
        """Make outputs safe (stop wheels, de-energize); must not raise for a device already gone."""

    def close(self) -> None:
        """Release the device."""


T = TypeVar("T")


class BackendRegistry(Generic[T]):
    """Name -> factory map for one kind of backend (e.g. "rangefinder")."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._factories: dict[str, Callable[..., T]] = {}

    def register(self, name: str) -> Callable[[Callable[..., T]], Callable[..., T]]:
        def decorator(factory: Callable[..., T]) -> Callable[..., T]:
            if name in self._factories:
                raise ValueError(f"{self.kind} backend {name!r} registered twice")
            self._factories[name] = factory
            return factory

        return decorator

    def names(self) -> list[str]:
        return sorted(self._factories)

    def create(self, name: str, **config: Any) -> T:
        """Build the named backend; unknown names raise UnknownBackendError listing the known ones."""
        try:
            factory = self._factories[name]
        except KeyError:
            raise UnknownBackendError(self.kind, name, self.names()) from None
        return factory(**config)
