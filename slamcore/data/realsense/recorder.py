"""Real RealSense recordings made without a camera: librealsense's software device streams
the frames given to it (depth z16 with its units, colour rgb8, the pinhole intrinsics, depth
registered to colour) and `rs.recorder` writes them in librealsense's own format, so tests and
benchmarks read them through the same code as a camera's recording.

librealsense 2.5x writes ROS 2 style `.db3` recordings (its recorder refuses another suffix).
A recording plays back in real time at the pace its frames were recorded, so `paced` feeds
the frames at their timestamps (a 30 Hz sequence takes its own duration to record).
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from slamcore.data.frame import Frame
from slamcore.data.realsense.library import device_error, realsense
from slamcore.formats.images import depth_to_units, rgb_to_uint8
from slamcore.geometry.intrinsics import Intrinsics

#: What the software device calls itself in the recording.
DEVICE_NAME = "slam software camera"
DEVICE_SERIAL = "000000000000"


def _rs_intrinsics(rs: Any, intr: Intrinsics) -> Any:
    out = rs.intrinsics()
    out.width, out.height = intr.width, intr.height
    out.fx, out.fy, out.ppx, out.ppy = intr.fx, intr.fy, intr.cx, intr.cy
    out.model, out.coeffs = rs.distortion.none, [0.0] * 5
    return out


def _stream(rs: Any, sensor: Any, kind: Any, uid: int, fmt: Any, bpp: int,
            intr: Intrinsics, fps: int) -> Any:
    vs = rs.video_stream()
    vs.type, vs.index, vs.uid = kind, 0, uid
    vs.width, vs.height, vs.fps, vs.bpp, vs.fmt = intr.width, intr.height, fps, bpp, fmt
    vs.intrinsics = _rs_intrinsics(rs, intr)
    return sensor.add_video_stream(vs)


class _Device:
    """A software device with a depth and a colour sensor, recorded to a file."""

    def __init__(self, rs: Any, path: Path, intr: Intrinsics, depth_scale: float, fps: int,
                 with_depth: bool) -> None:
        self.rs, self.unit = rs, 1.0 / depth_scale
        self.device = rs.software_device()
        self.device.register_info(rs.camera_info.name, DEVICE_NAME)
        self.device.register_info(rs.camera_info.serial_number, DEVICE_SERIAL)
        colour = self.device.add_sensor("Color")
        self.sensors = [(colour, _stream(rs, colour, rs.stream.color, 1, rs.format.rgb8, 3,
                                         intr, fps), 3)]
        if with_depth:
            depth = self.device.add_sensor("Depth")
            depth.add_read_only_option(rs.option.depth_units, self.unit)
            profile = _stream(rs, depth, rs.stream.depth, 0, rs.format.z16, 2, intr, fps)
            identity = rs.extrinsics()
            identity.rotation, identity.translation = [1, 0, 0, 0, 1, 0, 0, 0, 1], [0, 0, 0]
            profile.register_extrinsics_to(self.sensors[0][1], identity)
            self.sensors.insert(0, (depth, profile, 2))
        try:
            self.recorder = rs.recorder(str(path), self.device)
        except RuntimeError as exc:
            raise device_error(exc, f"cannot record {path}") from None
        for sensor, profile, _ in self.sensors:
            sensor.open(profile)
            sensor.start(lambda frame: None)
        self._keep: list[np.ndarray] = []  # librealsense reads the pixels after the call

    def send(self, number: int, timestamp: float, images: list[np.ndarray]) -> None:
        rs = self.rs
        for (sensor, profile, bpp), image in zip(self.sensors, images):
            pixels = np.ascontiguousarray(image)
            self._keep.append(pixels)
            frame = rs.software_video_frame()
            frame.pixels, frame.bpp, frame.stride = pixels, bpp, pixels.shape[1] * bpp
            frame.timestamp, frame.frame_number = timestamp * 1000.0, number
            frame.domain = rs.timestamp_domain.system_time
            frame.profile = profile.as_video_stream_profile()
            if bpp == 2:
                frame.depth_units = self.unit
            sensor.on_video_frame(frame)
        del self._keep[:-2 * len(self.sensors)]

    def close(self) -> None:
        for sensor, _, _ in self.sensors:
            sensor.stop()
            sensor.close()
        del self.recorder  # the file is complete when the recorder goes


def write_recording(path: Path, frames: Iterable[Frame], intrinsics: Intrinsics,
                    depth_scale: float, fps: int = 30, paced: bool = True,
                    with_depth: bool = True) -> Path:
    """Record `frames` (colour [0, 1], depth metres stored at `depth_scale` units per metre)
    as a RealSense recording at `path` (`.db3`). `paced`: each frame is sent at its
    timestamp after the first, so a real-time playback runs at the frames' own rate;
    `with_depth` False leaves the depth stream out (a broken recording, for tests)."""
    rs = realsense()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.unlink(missing_ok=True)
    device = _Device(rs, path, intrinsics, depth_scale, fps, with_depth)
    start: tuple[float, float] | None = None
    try:
        for k, frame in enumerate(frames):
            start = start or (time.perf_counter(), frame.timestamp)
            if paced:
                time.sleep(max(0.0, frame.timestamp - start[1] - (time.perf_counter() - start[0])))
            images: list[np.ndarray] = [rgb_to_uint8(frame.rgb)]
            if with_depth:
                images.insert(0, depth_to_units(frame.depth, depth_scale))
            device.send(k, frame.timestamp, images)
    finally:
        device.close()
    return path
