"""Publish a node's HealthTracker on /diagnostics (diagnostic_msgs/DiagnosticArray)."""

from __future__ import annotations

from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from speer_common.health import HealthTracker


class DiagnosticsPublisher:
    """One DiagnosticStatus per node, named `<node>: <component>`, published at `period_s`."""

    def __init__(self, node: Any, component: str, hardware_id: str, period_s: float = 1.0) -> None:
        self.node = node
        self.health = HealthTracker()
        self.name = f"{node.get_name()}: {component}"
        self.hardware_id = hardware_id
        self._pub = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._timer = node.create_timer(period_s, self.publish)

    def status(self) -> DiagnosticStatus:
        h = self.health
        return DiagnosticStatus(
            level=bytes([int(h.level)]),
            name=self.name,
            message=h.message,
            hardware_id=self.hardware_id,
            values=[KeyValue(key=k, value=v) for k, v in h.key_values()],
        )

    def publish(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.status = [self.status()]
        self._pub.publish(msg)
