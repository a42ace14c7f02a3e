"""ROS message decoding: every colour and depth encoding docs/vehicles.md "ROS bags" lists, row padding,
byte order, compressedDepth, CameraInfo (ROS 1 and ROS 2 spellings) and the pose types."""

from __future__ import annotations

from types import SimpleNamespace as NS

import cv2
import numpy as np
import pytest

from slamcore.data.rosbag.decode import (
    COMPRESSED_DEPTH_HEADER,
    camera_intrinsics,
    decode_colour,
    decode_depth,
    message_pose,
)
from slamcore.errors import DataError

RGB = np.arange(4 * 5 * 3, dtype=np.uint8).reshape(4, 5, 3)


def _image(pixels: np.ndarray, encoding: str, pad: int = 0, big: bool = False) -> NS:
    data = pixels.astype(pixels.dtype.newbyteorder(">" if big else "<"))
    rows = data.reshape(pixels.shape[0], -1).view(np.uint8)
    rows = np.concatenate([rows, np.zeros((rows.shape[0], pad), np.uint8)], axis=1)
    return NS(height=pixels.shape[0], width=pixels.shape[1], encoding=encoding,
              is_bigendian=int(big), step=rows.shape[1], data=rows.reshape(-1))


@pytest.mark.parametrize(("encoding", "pixels"), [
    ("rgb8", RGB), ("bgr8", RGB[..., ::-1]),
    ("rgba8", np.dstack([RGB, np.full((4, 5), 9, np.uint8)])),
    ("bgra8", np.dstack([RGB[..., ::-1], np.full((4, 5), 9, np.uint8)])),
])
def test_colour_encodings_and_row_padding(encoding: str, pixels: np.ndarray) -> None:
    got = decode_colour(_image(np.ascontiguousarray(pixels), encoding, pad=3), False, "/c")
    assert np.array_equal(got, RGB)


def test_mono8_and_compressed_colour() -> None:
    grey = RGB[..., 0].copy()
    assert np.array_equal(decode_colour(_image(grey, "mono8"), False, "/c"),
                          np.dstack([grey] * 3))
    _, png = cv2.imencode(".png", cv2.cvtColor(RGB, cv2.COLOR_RGB2BGR))
    assert np.array_equal(decode_colour(NS(format="png", data=png.reshape(-1)), True, "/c"), RGB)


def test_depth_encodings_byte_order_and_invalid_values() -> None:
    mm = np.array([[0, 1000, 2500], [65535, 1, 42]], np.uint16)
    for enc in ("16UC1", "mono16"):
        for big in (False, True):
            got = decode_depth(_image(mm, enc, pad=2, big=big), False, "/d")
            np.testing.assert_array_equal(got, (mm * np.float32(1e-3)).astype(np.float32))
    metres = np.array([[0.5, np.nan, -1.0], [np.inf, 2.25, 0.0]], np.float32)
    got = decode_depth(_image(metres, "32FC1"), False, "/d")
    assert got.tolist() == [[0.5, 0.0, 0.0], [0.0, 2.25, 0.0]]
    with pytest.raises(DataError, match="unsupported depth encoding '8UC3'"):
        decode_depth(_image(RGB, "8UC3"), False, "/d")


def test_compressed_depth_png() -> None:
    mm = np.array([[0, 1000], [2500, 7]], np.uint16)
    _, png = cv2.imencode(".png", mm)
    data = np.concatenate([np.zeros(COMPRESSED_DEPTH_HEADER, np.uint8), png.reshape(-1)])
    msg = NS(format="16UC1; compressedDepth png", data=data)
    np.testing.assert_array_equal(decode_depth(msg, True, "/d"),
                                  (mm * np.float32(1e-3)).astype(np.float32))
    with pytest.raises(DataError, match="unsupported compressed depth format"):
        decode_depth(NS(format="32FC1; compressedDepth", data=data), True, "/d")


def test_camera_info_both_spellings_and_distortion() -> None:
    k = [500.0, 0, 319.5, 0, 501.0, 239.5, 0, 0, 1]
    ros1 = NS(width=640, height=480, K=k, D=[0.0] * 5, distortion_model="plumb_bob")
    ros2 = NS(width=640, height=480, k=k, d=[0.1, -0.2, 0.0, 0.0, 0.01],
              distortion_model="plumb_bob")
    intr, dist = camera_intrinsics(ros1, "/i")
    assert (intr.fx, intr.fy, intr.cx, intr.cy, dist) == (500.0, 501.0, 319.5, 239.5, None)
    _, dist = camera_intrinsics(ros2, "/i")
    assert dist is not None and dist.tolist() == [0.1, -0.2, 0.0, 0.0, 0.01]
    with pytest.raises(DataError, match="unsupported distortion model 'equidistant'"):
        camera_intrinsics(NS(**{**vars(ros2), "distortion_model": "equidistant"}), "/i")


def test_pose_messages() -> None:
    p = NS(position=NS(x=1.0, y=2.0, z=3.0), orientation=NS(x=0.0, y=0.0, z=1.0, w=0.0))
    want = np.array([[-1.0, 0, 0, 1], [0, -1, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]])
    tr = NS(transform=NS(translation=p.position, rotation=p.orientation))
    for msg, kind in ((NS(pose=NS(pose=p)), "nav_msgs/msg/Odometry"),
                      (NS(pose=p), "geometry_msgs/msg/PoseStamped"),
                      (tr, "geometry_msgs/msg/TransformStamped")):
        np.testing.assert_allclose(message_pose(msg, kind), want, atol=1e-12)
