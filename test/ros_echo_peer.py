"""Second process for the round-trip test: echoes speer_msgs from `echo_in/<name>` to `echo_out/<name>`."""

from __future__ import annotations

import sys
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from speer_msgs.msg import BotTelemetry, IgnitionPlan, LandingSite, LaunchSolution

TYPES: dict[str, Any] = {
    "launch_solution": LaunchSolution,
    "landing_site": LandingSite,
    "bot_telemetry": BotTelemetry,
    "ignition_plan": IgnitionPlan,
}


class EchoPeer(Node):
    def __init__(self) -> None:
        super().__init__("echo_peer")
        self.pubs = {name: self.create_publisher(t, f"echo_out/{name}", 10) for name, t in TYPES.items()}
        self.subs = [
            self.create_subscription(t, f"echo_in/{name}", self.pubs[name].publish, 10) for name, t in TYPES.items()
        ]


def main() -> int:
    rclpy.init()
    node = EchoPeer()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
