"""A minimal node built only from the shared scaffolding, as every SPEER node is built.

Used by test_scaffolding.py in-process and as a subprocess (`python demo_backend_node.py`).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rclpy.node import Node
from std_msgs.msg import Float64

from speer_common.backend import BackendRegistry
from speer_common.diagnostics import DiagnosticsPublisher
from speer_common.node_main import run_node
from speer_common.params import ParamSpec, backend_spec, declare

REGISTRY: BackendRegistry[Any] = BackendRegistry("demo")


@REGISTRY.register("sim")
class SimDemoBackend:
    def __init__(self, gain: float) -> None:
        self.gain = gain

    def read(self) -> float:
        return 2.0 * self.gain


@REGISTRY.register("serial")
class SerialDemoBackend(SimDemoBackend):
    pass


class DemoNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("demo_backend_node", **kwargs)
        self.params = declare(
            self,
            [
                backend_spec(REGISTRY.names()),
                ParamSpec("gain", 1.0, "output gain, 1", min_value=0.0, max_value=10.0),
                ParamSpec("rate_hz", 20.0, "publish rate, Hz", min_value=1.0, max_value=100.0),
            ],
        )
        self.backend = REGISTRY.create(self.params["backend"], gain=self.params["gain"])
        self.diagnostics = DiagnosticsPublisher(self, "demo", hardware_id="demo-0", period_s=0.1)
        self.pub = self.create_publisher(Float64, "demo_value", 10)
        self.timer = self.create_timer(1.0 / self.params["rate_hz"], self.on_timer)

    def on_timer(self) -> None:
        self.pub.publish(Float64(data=self.backend.read()))
        self.diagnostics.health.count("reads")


def main() -> int:
    return run_node(DemoNode)


if __name__ == "__main__":
    sys.exit(main())
