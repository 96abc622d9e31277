"""The pixels and the camera matrix of standard camera messages, ROS-free: what the
perception node and the calibration from a bag (gaze_offline.calibration_bag) read from
``sensor_msgs/Image`` and ``sensor_msgs/CameraInfo`` (rclpy's messages or a bag
reader's decoded ones alike: only their fields are read)."""
from __future__ import annotations

import numpy as np

from .lens import Intrinsics


def image_array(msg, encoding: str, dtype, channels: int = 1) -> np.ndarray:
    """The pixels of an Image of ``encoding`` as an (H, W[, C]) array (ValueError otherwise)."""
    if msg.encoding != encoding:
        raise ValueError(f"encoding {msg.encoding!r}, expected {encoding}")
    item = np.dtype(dtype).itemsize * channels
    if msg.step != msg.width * item or len(msg.data) != msg.height * msg.step:
        raise ValueError(f"{msg.width}x{msg.height} image of step {msg.step} with {len(msg.data)} bytes")
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    a = np.frombuffer(bytes(msg.data), dtype=dt).astype(dtype)
    return a.reshape(msg.height, msg.width, channels) if channels > 1 else a.reshape(msg.height, msg.width)


def intrinsics_of(info) -> tuple[Intrinsics, float]:
    """The lens model's intrinsics from K, and k1 from D[0] (plumb_bob; 0 without D)."""
    k = info.k
    if not (k[0] > 0 and k[4] > 0 and info.width > 0 and info.height > 0):
        raise ValueError("camera info without a camera matrix")
    k1 = float(info.d[0]) if len(info.d) else 0.0
    return Intrinsics(int(info.width), int(info.height), float(k[0]), float(k[4]), float(k[2]), float(k[5])), k1
