"""Record every topic a node can see into an McapRecorder (raw CDR, rosbag2-compatible).

Attaches to an existing node (the mission CLI's, or a recorder executable's): a timer discovers new
topics and subscribes raw, so nothing is deserialised on the recording path.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable
from typing import Any

from speer_common.recording import McapRecorder, RecordingError


def message_class(type_name: str) -> Any:
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class TopicRecorder:
    """Subscribe to every topic (except `exclude`) as it appears and write it to `recorder`."""

    def __init__(self, node: Any, recorder: McapRecorder, exclude: Iterable[str] = (), period_s: float = 0.2) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self.node, self.recorder = node, recorder
        self.exclude = set(exclude)
        self._subs: dict[str, Any] = {}
        self._qos = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
        self.errors: dict[str, str] = {}
        self.discover()
        self._timer = node.create_timer(period_s, self.discover)

    def discover(self) -> None:
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self._subs or topic in self.exclude or topic in self.errors or not types:
                continue
            type_name = types[0]
            try:
                cls = message_class(type_name)
                self.recorder.add_channel(topic, type_name)
            except (ImportError, AttributeError, ValueError, RecordingError) as exc:
                self.errors[topic] = f"{type_name}: {exc}"
                continue
            self._subs[topic] = self.node.create_subscription(
                cls, topic, self._callback(topic, type_name), self._qos, raw=True
            )

    def _callback(self, topic: str, type_name: str) -> Any:
        def on_message(data: bytes) -> None:
            now = self.node.get_clock().now().nanoseconds
            self.recorder.add(topic, type_name, data, now)

        return on_message

    def topics(self) -> list[str]:
        return sorted(self._subs)

    def stop(self) -> None:
        self._timer.cancel()
        for sub in self._subs.values():
            self.node.destroy_subscription(sub)
        self._subs.clear()
