"""What the world says happened, as the operator collects it during a mission (launch truth, pose,
phase, touchdown, the survey image), for the report and its plots."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any


def msg_to_dict(msg: Any) -> Any:
    """A ROS message as plain data (for JSON): fields by name, arrays as lists."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {k: msg_to_dict(getattr(msg, k)) for k in msg.get_fields_and_field_types()}
    if isinstance(msg, list | tuple):
        return [msg_to_dict(x) for x in msg]
    if hasattr(msg, "tolist"):
        return msg.tolist()
    if isinstance(msg, bytes):
        return list(msg)
    return msg


def stamp_s(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def terrain_to_launch(x: float, y: float, azimuth_rad: float) -> tuple[float, float]:
    """A terrain-frame (x, y) in the launch frame at the rover's heading azimuth_rad: the launch frame
    turns with the rover about the same origin (terrain = Rz(azimuth) launch)."""
    c, s = math.cos(azimuth_rad), math.sin(azimuth_rad)
    return c * x + s * y, -s * x + c * y


class TruthCollector:
    """The world's truth over ROS: trajectory samples, launch truth, touchdown (first floor contact)."""

    def __init__(self, node: Any, azimuth_rad: float = 0.0) -> None:
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from std_msgs.msg import String

        self.node = node
        self.trajectory: list[tuple[float, ...]] = []  # (t, x, y, z, vx, vy, vz), launch frame
        self.azimuth_rad = azimuth_rad  # the current launch's frame (terrain = Rz(az) launch)
        self._twist: Any = None
        self.phase = ""
        self.launch: dict[str, Any] = {}
        self.touchdown: dict[str, Any] = {}
        node.create_subscription(PoseStamped, "/sim/bot_pose", self.on_pose, 50)
        node.create_subscription(TwistStamped, "/sim/bot_twist", self.on_twist, 50)
        node.create_subscription(String, "/sim/bot_phase", self.on_phase, 50)
        from speer_msgs.msg import ActuatorEvent

        self._EVENT_SET_AZIMUTH = ActuatorEvent.EVENT_SET_AZIMUTH
        self._EVENT_SET_WHEELS = ActuatorEvent.EVENT_SET_WHEELS
        self.wheels_radps = (0.0, 0.0)  # the wheels' true speeds, as the sim drive last told the world
        node.create_subscription(ActuatorEvent, "/sim/actuator_events", self.on_event, 50)
        from sensor_msgs.msg import Image

        self.overlay: Any = None
        self.camera_frames = 0
        node.create_subscription(Image, "/launcher/site_overlay", self.on_overlay, 2)
        node.create_subscription(Image, "/launcher/camera/image_raw", self.on_camera, 2)
        self._truth_sub: Any = None

    def attach_launch_truth(self) -> None:
        """Subscribe to /sim/launch_truth with whatever type the world advertises (read by field name)."""
        if self._truth_sub is not None:
            return
        from rclpy.qos import DurabilityPolicy, QoSProfile

        from speer_common.ros_recorder import message_class

        for topic, types in self.node.get_topic_names_and_types():
            if topic == "/sim/launch_truth" and types:
                qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
                self._truth_sub = self.node.create_subscription(message_class(types[0]), topic, self.on_launch, qos)

    def on_camera(self, msg: Any) -> None:
        self.camera_frames += 1

    def on_overlay(self, msg: Any) -> None:
        self.overlay = msg

    def save_overlay(self, path: Path) -> bool:
        """The site selector's last overlay image as PNG (candidates, rejects, the choice)."""
        msg = self.overlay
        if msg is None:
            return False
        import cv2
        import numpy as np

        channels = {"bgr8": 3, "rgb8": 3, "mono8": 1}.get(msg.encoding)
        if channels is None:
            return False
        img = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(msg.height, msg.step)[:, : msg.width * channels]
        img = img.reshape(msg.height, msg.width, channels) if channels == 3 else img.reshape(msg.height, msg.width)
        if msg.encoding == "rgb8":
            img = img[:, :, ::-1]
        return bool(cv2.imwrite(str(path), img))

    def to_launch_frame(self, x: float, y: float) -> tuple[float, float]:
        """A terrain-frame (x, y) in the launch frame of this launch (the plan's and the site's frame)."""
        return terrain_to_launch(x, y, self.azimuth_rad)

    def on_launch(self, msg: Any) -> None:
        self.launch = msg_to_dict(msg)
        self.azimuth_rad = float(msg.launch_azimuth_rad)
        if msg.landed:  # the world's exact first contact (better than the pose samples)
            p, v = msg.touchdown_position_m, msg.touchdown_velocity_mps
            x, y = self.to_launch_frame(p.x, p.y)
            self.touchdown = {
                "t_s": stamp_s(msg.touchdown_stamp),
                "frame": "launch",
                "x_m": x,
                "y_m": y,
                "z_m": p.z,
                "speed_mps": float(msg.touchdown_speed_mps),
                "vz_mps": v.z,
                "source": "launch_truth",
            }

    def new_launch(self) -> None:
        self.launch, self.touchdown, self.trajectory = {}, {}, []

    def snapshot(self) -> dict[str, Any]:
        return {"launch": dict(self.launch), "touchdown": dict(self.touchdown), "trajectory": list(self.trajectory)}

    def on_event(self, msg: Any) -> None:
        if msg.event == self._EVENT_SET_AZIMUTH and len(msg.value) >= 1 and math.isfinite(msg.value[0]):
            self.azimuth_rad = float(msg.value[0])  # the rover's new heading (the world's truth confirms it)
        elif msg.event == self._EVENT_SET_WHEELS and len(msg.value) >= 2:
            self.wheels_radps = (float(msg.value[0]), float(msg.value[1]))

    def on_twist(self, msg: Any) -> None:
        self._twist = msg

    def on_phase(self, msg: Any) -> None:
        self.phase = msg.data

    def on_pose(self, msg: Any) -> None:
        tw = self._twist
        if tw is None or self.phase not in ("flying", "landed"):
            return
        p, v = msg.pose.position, tw.twist.linear
        px, py = self.to_launch_frame(p.x, p.y)
        vx, vy = self.to_launch_frame(v.x, v.y)
        sample = (stamp_s(msg.header.stamp), px, py, p.z, vx, vy, v.z)
        if self.phase == "flying":
            self.trajectory.append(sample)
        elif not self.touchdown and not self.launch.get("landed"):
            last = self.trajectory[-1] if self.trajectory else sample
            self.touchdown = {
                "t_s": last[0],
                "frame": "launch",
                "x_m": px,
                "y_m": py,
                "z_m": p.z,
                "speed_mps": math.sqrt(last[4] ** 2 + last[5] ** 2 + last[6] ** 2),
                "source": "pose",
            }
