"""sensor_msgs/Image <-> numpy without rclpy: the site selector's frames and the calibration verbs'
recorded ones decode the same way (and refuse the same malformed messages)."""

from __future__ import annotations

from typing import Any

import numpy as np

from speer_common.plan import InputError


def image_from_msg(msg: Any) -> np.ndarray:
    """sensor_msgs/Image -> ndarray; InputError for encodings or sizes that do not add up."""
    enc = msg.encoding.lower()
    channels, dtype = {"mono8": (1, np.uint8), "bgr8": (3, np.uint8), "rgb8": (3, np.uint8),
                       "mono16": (1, np.uint16)}.get(enc, (0, np.uint8))
    if channels == 0:
        raise InputError(f"image encoding {msg.encoding!r} not supported (mono8, bgr8, rgb8, mono16)")
    item = np.dtype(dtype).itemsize
    need = msg.height * msg.width * channels * item
    row_bytes = msg.width * channels * item
    if msg.height == 0 or msg.width == 0 or msg.step < row_bytes or len(msg.data) < msg.step * msg.height:
        raise InputError(f"image {msg.width}x{msg.height} {enc}: step {msg.step}, {len(msg.data)} bytes (need {need})")
    rows = np.frombuffer(bytes(msg.data), dtype=np.uint8)[: msg.step * msg.height].reshape(msg.height, msg.step)
    rows = rows[:, :row_bytes]
    a = np.ascontiguousarray(rows).view(dtype).reshape(msg.height, msg.width, channels)
    if enc == "rgb8":
        a = a[:, :, ::-1]
    return a[:, :, 0] if channels == 1 else a
