"""Small ROS 1 / ROS 2 recordings written with `rosbags` from the bundled sample sequence.

The colour images go in losslessly (rgb8 / bgr8 Image or a PNG CompressedImage), depth as
32FC1 metres (the sample's own values, exact) or 16UC1 millimetres (the sample rounded to
mm), CameraInfo with the sample's intrinsics, and the ground truth as PoseStamped,
Odometry or tf (child frame = the images' frame_id).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from slamcore.data.sequence import Sequence
from slamcore.formats.images import read_depth_units, read_rgb
from slamcore.geometry.quaternion import pose_to_tq
from tests.present import present

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"
FRAME_ID = "camera_color_optical_frame"


@dataclass(frozen=True)
class BagSpec:
    """What to write. `drop_depth`: frame indices written without a depth message."""

    frames: int = 6
    colour: str = "rgb8"  # rgb8 | bgr8 | png (CompressedImage)
    depth: str = "32FC1"  # 32FC1 | 16UC1 | any other string: written as 32FC1 data
    pose: str = "pose"  # pose | odom | tf | none
    images: bool = True
    info: bool = True
    drop_depth: tuple[int, ...] = ()
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)


def _ns(t: float) -> int:
    return round(t * 1e9)


def _header(ts, i: int, t: float, ros1: bool):  # type: ignore[no-untyped-def]
    stamp = ts.types["builtin_interfaces/msg/Time"](sec=_ns(t) // 10**9, nanosec=_ns(t) % 10**9)
    extra = {"seq": i} if ros1 else {}
    return ts.types["std_msgs/msg/Header"](stamp=stamp, frame_id=FRAME_ID, **extra)


def _image(ts, header, pixels: np.ndarray, encoding: str):  # type: ignore[no-untyped-def]
    pixels = np.ascontiguousarray(pixels)
    h, w = pixels.shape[:2]
    return ts.types["sensor_msgs/msg/Image"](
        header=header, height=h, width=w, encoding=encoding, is_bigendian=0,
        step=pixels.strides[0], data=pixels.reshape(-1).view(np.uint8))


def _colour(ts, header, rgb: np.ndarray, how: str):  # type: ignore[no-untyped-def]
    if how == "png":
        _ok, png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        return ts.types["sensor_msgs/msg/CompressedImage"](header=header, format="png",
                                                           data=png.reshape(-1))
    return _image(ts, header, rgb if how == "rgb8" else rgb[..., ::-1], how)


def _depth(ts, header, units: np.ndarray, scale: float, how: str):  # type: ignore[no-untyped-def]
    if how == "16UC1":
        mm = np.rint(units.astype(np.float64) / scale * 1000).astype(np.uint16)
        return _image(ts, header, mm, "16UC1")
    metres = (units.astype(np.float32) / np.float32(scale)).astype(np.float32)
    return _image(ts, header, metres, how)


def _info(ts, header, seq: Sequence, ros1: bool,  # type: ignore[no-untyped-def]
          distortion: tuple[float, ...]):
    k = seq.meta.intrinsics
    mat = np.array([k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1], dtype=np.float64)
    proj = np.array([k.fx, 0, k.cx, 0, 0, k.fy, k.cy, 0, 0, 0, 1, 0], dtype=np.float64)
    roi = ts.types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0,
                                                       width=0, do_rectify=False)
    names = ("D", "K", "R", "P") if ros1 else ("d", "k", "r", "p")
    arrays = dict(zip(names, (np.asarray(distortion, np.float64), mat, np.eye(3).reshape(-1), proj)))
    return ts.types["sensor_msgs/msg/CameraInfo"](
        header=header, height=k.height, width=k.width, distortion_model="plumb_bob",
        binning_x=0, binning_y=0, roi=roi, **arrays)


def _pose_msg(ts, header, pose: np.ndarray, how: str):  # type: ignore[no-untyped-def]
    t, q = pose_to_tq(pose)
    g = ts.types
    point = g["geometry_msgs/msg/Point"](x=t[0], y=t[1], z=t[2])
    quat = g["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])
    p = g["geometry_msgs/msg/Pose"](position=point, orientation=quat)
    world = type(header)(**{**{f: getattr(header, f) for f in header.__dataclass_fields__},
                            "frame_id": "map"})
    if how == "pose":
        return g["geometry_msgs/msg/PoseStamped"](header=world, pose=p)
    if how == "odom":
        cov = np.zeros(36)
        twist = g["geometry_msgs/msg/Twist"](linear=g["geometry_msgs/msg/Vector3"](x=0, y=0, z=0),
                                             angular=g["geometry_msgs/msg/Vector3"](x=0, y=0, z=0))
        return g["nav_msgs/msg/Odometry"](
            header=world, child_frame_id=FRAME_ID,
            pose=g["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=cov),
            twist=g["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov))
    vec = g["geometry_msgs/msg/Vector3"](x=t[0], y=t[1], z=t[2])
    tr = g["geometry_msgs/msg/TransformStamped"](
        header=world, child_frame_id=FRAME_ID,
        transform=g["geometry_msgs/msg/Transform"](translation=vec, rotation=quat))
    return g["tf2_msgs/msg/TFMessage"](transforms=[tr])


POSE_TYPES = {"pose": "geometry_msgs/msg/PoseStamped", "odom": "nav_msgs/msg/Odometry",
              "tf": "tf2_msgs/msg/TFMessage"}
POSE_TOPICS = {"pose": "/gt_pose", "odom": "/odom", "tf": "/tf"}


def _messages(spec: BagSpec, ts, ros1: bool):  # type: ignore[no-untyped-def]
    """(topic, msgtype, time ns, message) in time order."""
    seq = Sequence(SAMPLE)
    stamps, poses = seq.timestamps, seq.gt_poses
    scale = seq.meta.depth_scale
    out = []
    for i in range(spec.frames):
        t = float(stamps[i])
        h = _header(ts, i, t, ros1)
        rgb = read_rgb(SAMPLE / "rgb" / f"{i:06d}.png")
        units = read_depth_units(SAMPLE / "depth" / f"{i:06d}.png")
        if spec.images:
            kind = "sensor_msgs/msg/CompressedImage" if spec.colour == "png" else \
                "sensor_msgs/msg/Image"
            out.append(("/camera/color/image_raw", kind, _ns(t), _colour(ts, h, rgb, spec.colour)))
            if i not in spec.drop_depth:
                out.append(("/camera/depth/image_raw", "sensor_msgs/msg/Image", _ns(t),
                            _depth(ts, h, units, scale, spec.depth)))
        if spec.info:
            out.append(("/camera/color/camera_info", "sensor_msgs/msg/CameraInfo", _ns(t),
                        _info(ts, h, seq, ros1, spec.distortion)))
        if spec.pose != "none":
            out.append((POSE_TOPICS[spec.pose], POSE_TYPES[spec.pose], _ns(t),
                        _pose_msg(ts, h, present(poses)[i], spec.pose)))
    out.append(("/diagnostics_text", "std_msgs/msg/String", _ns(float(stamps[0])),
                ts.types["std_msgs/msg/String"](data="hello")))
    return sorted(out, key=lambda m: m[2])


def write_bag(path: Path, spec: BagSpec = BagSpec()) -> Path:
    """Write `spec` as `path`: `.bag` (ROS 1), `.mcap` or `.db3` file (ROS 2; the folder is
    made beside and the storage file returned), or a folder name (ROS 2 sqlite3 folder)."""
    ros1 = path.suffix == ".bag"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    writer: Writer1 | Writer2
    if ros1:
        writer = Writer1(path)
        ser = ts.serialize_ros1
    else:
        plugin = StoragePlugin.MCAP if path.suffix == ".mcap" else StoragePlugin.SQLITE3
        folder = path.with_suffix("") if path.suffix else path
        writer = Writer2(folder, version=9, storage_plugin=plugin)
        ser = ts.serialize_cdr
    if ros1 and spec.pose == "tf":
        ts2 = get_typestore(Stores.ROS2_HUMBLE)  # ROS 1's store lacks tf2_msgs
        ts.register({"tf2_msgs/msg/TFMessage": ts2.fielddefs["tf2_msgs/msg/TFMessage"]})
    msgs = _messages(spec, ts, ros1)
    with writer:
        conns = {}
        for topic, msgtype, _, _ in msgs:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
        for topic, msgtype, t, msg in msgs:
            writer.write(conns[topic], t, ser(msg, msgtype))
    if ros1:
        return path
    storage = sorted(p for p in folder.iterdir() if p.suffix in (".db3", ".mcap"))
    return storage[0] if path.suffix else folder
