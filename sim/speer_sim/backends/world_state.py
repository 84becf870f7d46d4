"""The launcher's hardware as the world holds it (`/sim/launcher_joints`, latched): what a sim backend
adopts when its node starts on a world that already ran, as the real devices keep their state
while the software is gone (the Tic holds its spring, the Maestro keeps its last pulses)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

JOINTS_TOPIC = "/sim/launcher_joints"
WAIT_S = 2.0  # with no world publishing its state, a device answers as fresh from power-up after this (wall s)


class WorldJoints:
    """Subscribes the world's joints on `node`; `on_state(joints)` runs on the first message (with
    `every`, on each) with {name: (position, velocity)}. `heard` says whether the world answered; `waited_out` whether
    WAIT_S passed with no world publishing its state at all (then the backend starts as fresh from
    power-up). While a world publishes, the backend waits for its state however long the node
    takes to spin (a composed launcher builds ten nodes before its executor runs)."""

    def __init__(self, node: Any, on_state: Callable[[dict[str, tuple[float, float]]], None],
                 every: bool = False) -> None:
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from sensor_msgs.msg import JointState

        self.on_state = on_state
        self.every = every  # on_state for every message (a device that reports, not one that holds)
        self.node = node
        self.heard = False
        self._deadline = time.monotonic() + WAIT_S
        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(JointState, JOINTS_TOPIC, self._on_msg, qos)

    @property
    def waited_out(self) -> bool:
        if self.heard or time.monotonic() < self._deadline:
            return False
        return self.node.count_publishers(JOINTS_TOPIC) == 0

    def _on_msg(self, msg: Any) -> None:
        joints = {}
        for i, name in enumerate(msg.name):
            pos = float(msg.position[i]) if i < len(msg.position) else math.nan
            vel = float(msg.velocity[i]) if i < len(msg.velocity) else math.nan
            joints[str(name)] = (pos, vel)
        first = not self.heard
        self.heard = True
        if first or self.every:  # a holding device adopts the state at start: then its own model is the truth
            self.on_state(joints)
