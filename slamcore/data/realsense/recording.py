"""RealSense recordings as `slam prepare` sources: told from other ROS bags by librealsense's
layout (its `/device_0/sensor_N/...` topics; read without pyrealsense2), and read frame by
frame in order through the same stream code as a camera (`stream.open_recording`).

Convention: frames as `Frame`s (colour [0, 1], depth metres = units / `depth_scale`), no
ground-truth poses (a RealSense recording holds none).
"""

from __future__ import annotations

import sqlite3
from collections.abc import Generator
from pathlib import Path

from slamcore.data.frame import Frame
from slamcore.data.realsense.stream import CameraFrame, CameraInfo, open_recording
from slamcore.data.sequence import frame_from_images
from slamcore.errors import DataError
from slamcore.formats.images import units_to_metres
from slamcore.geometry.intrinsics import Intrinsics

#: Suffixes of the recordings librealsense writes: `.db3` (2.5x, ROS 2 style), `.bag` (2.4x).
RECORDING_SUFFIXES = (".db3", ".bag")
#: The topic prefix of librealsense's recordings.
DEVICE_TOPIC = "/device_0/sensor_"


def _topics(path: Path) -> list[str]:
    """Topic names of a `.db3` (its sqlite `topics` table) or a ROS 1 `.bag`."""
    if path.suffix.lower() == ".db3":
        try:
            with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as db:
                return [str(row[0]) for row in db.execute("SELECT name FROM topics")]
        except sqlite3.Error:
            return []
    from rosbags.rosbag1 import Reader, ReaderError

    try:
        with Reader(path) as reader:
            return [c.topic for c in reader.connections]
    except (ReaderError, OSError, ValueError):
        return []


def is_realsense_recording(path: Path) -> bool:
    """Whether `path` is a file librealsense recorded (by its topics)."""
    path = Path(path)
    if not (path.is_file() and path.suffix.lower() in RECORDING_SUFFIXES):
        return False
    return any(t.startswith(DEVICE_TOPIC) for t in _topics(path))


def camera_frame(cf: CameraFrame, index: int, depth_scale: float, size: Intrinsics) -> Frame:
    """A camera's frame as every stage reads frames (resized to `size` as a prepared
    sequence is read: the same arrays as this frame written and read back)."""
    return frame_from_images(index, cf.timestamp, cf.rgb, units_to_metres(cf.depth, depth_scale),
                             size)


class RecordedFrames:
    """The frames of a recording by index, played as fast as they are read; reading them in
    order plays it once (an earlier frame plays it again from the start)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        stream = open_recording(self.path, realtime=False)
        self.info: CameraInfo = stream.info
        self.timestamps = [f.timestamp for f in stream.frames()]
        if not self.timestamps:
            raise DataError(f"RealSense recording {self.path} holds no depth + colour frame")
        self._frames: Generator[CameraFrame, None, None] | None = None
        self._next = 0

    def __len__(self) -> int:
        return len(self.timestamps)

    def load(self, i: int) -> Frame:
        if self._frames is None or i < self._next:
            self.close()
            self._frames, self._next = open_recording(self.path, realtime=False).frames(), 0
        while True:
            cf = next(self._frames, None)
            if cf is None:
                raise DataError(f"{self.path}: frame {i} did not play back (the recording "
                                f"played {len(self)} frames before)")
            self._next += 1
            if self._next - 1 == i:
                if self._next == len(self):
                    self.close()
                return camera_frame(cf, i, self.info.depth_scale, self.info.intrinsics)

    def close(self) -> None:
        """Stop the playback in progress (reading on plays the recording again)."""
        if self._frames is not None:
            self._frames.close()
            self._frames = None
