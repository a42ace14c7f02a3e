"""A RealSense stream: a live camera or a recording played back, through one librealsense
pipeline. Only the opening differs (`open_camera`: a device by serial with the profile
asked for; `open_recording`: a file played in real time or as fast as it is read); frames,
alignment, intrinsics, depth units and the end of the stream are the same code.

Convention: colour RGB 8-bit; depth 16-bit units of `CameraInfo.depth_unit_m` metres (0 =
invalid), aligned to the colour camera (by `rs.align` when the streams are not already
registered); timestamps in seconds from librealsense's frame timestamps (milliseconds);
intrinsics are the colour stream's (pinhole, floats).
"""

from __future__ import annotations

import logging
import queue
import threading
from collections import deque
from collections.abc import Callable, Generator, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from slamcore.data.realsense.library import device_error, realsense
from slamcore.errors import CameraError
from slamcore.geometry.intrinsics import Intrinsics

log = logging.getLogger(__name__)

#: Seconds without a frame after which a live camera counts as gone (unplugged).
LIVE_TIMEOUT_S = 5.0
#: How long one wait for a frame lasts (ms); a recording's end is checked between waits.
WAIT_MS = 1000
#: Framesets held between the camera and their reader.
QUEUE_FRAMES = 4
#: Colour formats a recording may hold, and how each becomes RGB.
COLOUR_CONVERSIONS = {"rgb8": None, "bgr8": cv2.COLOR_BGR2RGB, "rgba8": cv2.COLOR_RGBA2RGB,
                      "bgra8": cv2.COLOR_BGRA2RGB}


@dataclass(frozen=True)
class StreamRequest:
    """The depth and colour profile asked of a live camera (the `camera` config section)."""

    width: int = 640
    height: int = 480
    fps: int = 30

    def label(self) -> str:
        return f"{self.width}x{self.height} @ {self.fps} fps"


@dataclass(frozen=True)
class CameraFrame:
    """One aligned depth + colour pair. Shape: rgb (H, W, 3) uint8; depth (H, W) uint16."""

    number: int
    timestamp: float
    rgb: NDArray[np.uint8]
    depth: NDArray[np.uint16]


@dataclass(frozen=True)
class CameraInfo:
    """What the device (or the recording) says about itself.

    Convention: `depth_unit_m` metres per depth unit (the depth sensor's depth scale);
    `depth_scale` units per metre, as a prepared sequence stores depth."""

    source: str  # realsense:SERIAL, or the recording's path
    name: str
    serial: str
    intrinsics: Intrinsics
    depth_unit_m: float
    fps: float
    aligned: bool  # True: librealsense reprojects depth to colour (rs.align)

    @property
    def depth_scale(self) -> float:
        return round(1.0 / self.depth_unit_m, 3)

    def record(self) -> dict[str, Any]:
        """As the run's manifest records it."""
        return {**asdict(self), "intrinsics": asdict(self.intrinsics),
                "depth_scale": self.depth_scale}


def _intrinsics(profile: Any) -> Intrinsics:
    i = profile.as_video_stream_profile().get_intrinsics()
    return Intrinsics(int(i.width), int(i.height), float(i.fx), float(i.fy), float(i.ppx),
                      float(i.ppy))


def _registered(rs: Any, depth: Any, colour: Any) -> bool:
    """Whether depth already lies on the colour camera's pixels (same intrinsics, identity
    extrinsics): then `rs.align` is skipped, since it would only resample the same grid."""
    ext = depth.get_extrinsics_to(colour)
    same = np.allclose(ext.rotation, np.eye(3).ravel()) and np.allclose(ext.translation, 0)
    return same and _intrinsics(depth) == _intrinsics(colour)


def describe_profiles(profiles: list[Any]) -> str:
    """`Depth 640x480 z16 @ 30 fps, ...` of video stream profiles."""
    out = []
    for p in profiles:
        v = p.as_video_stream_profile()
        out.append(f"{p.stream_name()} {v.width()}x{v.height()} {str(p.format()).split('.')[-1]}"
                   f" @ {p.fps()} fps")
    return ", ".join(dict.fromkeys(out)) or "none"


def offered(device: Any, stream: Any, fmt: Any) -> list[tuple[int, int, int]]:
    """(width, height, fps) of every profile of `stream` in `fmt` the device offers."""
    found = set()
    for sensor in device.query_sensors():
        for p in sensor.get_stream_profiles():
            if p.stream_type() == stream and p.format() == fmt and p.is_video_stream_profile():
                v = p.as_video_stream_profile()
                found.add((int(v.width()), int(v.height()), int(p.fps())))
    return sorted(found)


def check_request(choices: dict[str, list[tuple[int, int, int]]], request: StreamRequest,
                  device: str) -> None:
    """A `CameraError` listing what `device` offers when a stream lacks the profile asked."""
    want = (request.width, request.height, request.fps)
    for name, profiles in choices.items():
        if want not in profiles:
            listed = ", ".join(f"{w}x{h}@{f}" for w, h, f in profiles) or "none"
            raise CameraError(
                f"{device} does not offer {name} at {request.label()} (it offers {listed}); "
                "choose one with --set camera.width=W --set camera.height=H --set camera.fps=F")


class _Pairing:
    """Depth and colour frames, each stream in its own order, paired by timestamp: the two
    oldest frames pair when they lie within half a frame period, else the older is dropped
    (it has no partner). Deterministic whatever the two sensors' threads interleave, so a
    recording played as fast as it is read gives the same pairs each time."""

    def __init__(self, rs: Any, tolerance_s: float,
                 deliver: Callable[[tuple[Any, Any]], None]) -> None:
        self.tolerance_ms = tolerance_s * 1000
        self.waiting: dict[bool, deque[Any]] = {True: deque(), False: deque()}
        self.lock = threading.Lock()
        self.depth_kind = rs.stream.depth
        self.deliver = deliver

    def add(self, frame: Any) -> None:
        frame.keep()
        with self.lock:
            self.waiting[frame.get_profile().stream_type() == self.depth_kind].append(frame)
            depth, colour = self.waiting[True], self.waiting[False]
            while depth and colour:
                dt = depth[0].get_timestamp() - colour[0].get_timestamp()
                if abs(dt) <= self.tolerance_ms:
                    self.deliver((depth.popleft(), colour.popleft()))
                else:
                    (depth if dt < 0 else colour).popleft()


class _Frameset:
    """A depth and a colour frame made one librealsense frameset (what `rs.align` takes),
    by a processing block invoked from one thread at a time."""

    def __init__(self, rs: Any) -> None:
        self.partner: Any = None
        self.made: list[Any] = []
        self.block = rs.processing_block(self._compose)
        self.block.start(self.made.append)

    def _compose(self, depth: Any, source: Any) -> None:
        source.frame_ready(source.allocate_composite_frame([depth, self.partner]))

    def __call__(self, depth: Any, colour: Any) -> Any:
        self.partner = colour
        self.block.invoke(depth)
        self.partner = None
        return self.made.pop().as_frameset()


class RealSenseStream:
    """An opened (not yet started) stream of a device's depth and colour profiles;
    `raw_frames()` starts it and yields (depth, colour) frame pairs until the recording ends, the
    camera stops or `stop()` is called; `convert` aligns one and copies it out. A recording
    played as fast as it is read waits for each frameset to be taken (every frame); in real
    time the frames arrive at their pace whether or not they are taken."""

    def __init__(self, rs: Any, device: Any, profiles: list[Any], info: CameraInfo,
                 realtime: bool) -> None:
        self.rs, self.device, self.profiles, self.info = rs, device, profiles, info
        self.player = device.as_playback() if device.is_playback() else None
        self.realtime = realtime
        self._align = rs.align(rs.stream.color) if info.aligned else None
        self._frameset = _Frameset(rs) if info.aligned else None
        self._queue: queue.Queue[tuple[Any, Any]] = queue.Queue(maxsize=QUEUE_FRAMES)
        self._stopped = False
        self._sensors: list[Any] = []

    def frames(self) -> Generator[CameraFrame, None, None]:
        """Every frameset of `raw_frames`, converted."""
        for raw in self.raw_frames():
            yield self.convert(raw)

    def raw_frames(self) -> Iterator[tuple[Any, Any]]:
        """Framesets in arrival order. A camera that stops streaming, or a stream error, is
        a `CameraError` after the frames it delivered."""
        self._start()
        waited = 0.0
        try:
            while not self._stopped:
                try:
                    raw = self._queue.get(timeout=WAIT_MS / 1000)
                except queue.Empty:
                    if self.player is not None and \
                            self.player.current_status() == self.rs.playback_status.stopped:
                        return  # the recording's end
                    waited += WAIT_MS / 1000
                    if self.player is None and waited >= LIVE_TIMEOUT_S:
                        raise CameraError(f"{self.info.source} sent no frame for "
                                          f"{waited:.0f} s (unplugged?)") from None
                    continue
                waited = 0.0
                yield raw
        finally:
            self._halt()

    def stop(self) -> None:
        """Ask `raw_frames()` to end at its next frame (any thread)."""
        self._stopped = True

    def _deliver(self, frameset: tuple[Any, Any]) -> None:
        if self.player is not None and not self.realtime:
            while not self._stopped:  # the playback waits for the frames to be taken
                try:
                    self._queue.put(frameset, timeout=0.1)
                    return
                except queue.Full:
                    continue
        elif not self._stopped:
            if self._queue.full():  # nobody is taking them: a live stream moves on
                self._queue.get_nowait()
            self._queue.put_nowait(frameset)

    def _start(self) -> None:
        if self.player is not None:  # paused until every sensor listens: a recording's
            self.player.set_real_time(self.realtime)  # first frame reaches each of them
            self.player.pause()
        pairing = _Pairing(self.rs, 0.5 / max(self.info.fps, 1.0), self._deliver)
        by_sensor: dict[int, tuple[Any, list[Any]]] = {}
        for sensor, profile in self.profiles:
            by_sensor.setdefault(id(sensor), (sensor, []))[1].append(profile)
        try:
            for sensor, profiles in by_sensor.values():
                sensor.open(profiles)
                self._sensors.append(sensor)
                sensor.start(pairing.add)
            if self.player is not None:
                self.player.resume()
        except RuntimeError as exc:
            self._halt()
            raise device_error(exc, f"cannot start {self.info.source}") from None

    def _halt(self) -> None:
        self._stopped = True
        while not self._queue.empty():
            self._queue.get_nowait()
        for sensor in self._sensors:
            try:
                sensor.stop()
                sensor.close()
            except RuntimeError as exc:  # an unplugged camera may refuse: nothing to save
                log.warning("stopping %s: %s", self.info.source, exc)
        self._sensors = []

    def convert(self, raw: tuple[Any, Any]) -> CameraFrame:
        """A depth + colour pair aligned to colour (when not registered already), copied
        out (from one thread at a time)."""
        depth, colour = raw
        if self._align is not None and self._frameset is not None:
            aligned = self._align.process(self._frameset(depth, colour))
            depth, colour = aligned.get_depth_frame(), aligned.get_color_frame()
        rgb = np.asanyarray(colour.get_data())
        code = COLOUR_CONVERSIONS[_format(colour.get_profile())]
        rgb = rgb.copy() if code is None else cv2.cvtColor(rgb, code)
        return CameraFrame(int(colour.get_frame_number()), stamp_seconds(colour.get_timestamp()),
                           rgb, np.asanyarray(depth.get_data()).copy())


def stamp_seconds(milliseconds: float) -> float:
    """librealsense's frame timestamp (ms) in seconds, to the microsecond it is stored to."""
    return round(float(milliseconds) / 1000.0, 6)


def _format(profile: Any) -> str:
    return str(profile.format()).split(".")[-1]


def _profiles(rs: Any, device: Any, pick: Callable[[Any, Any], bool],
              source: str) -> tuple[Any, Any]:
    """(sensor, profile) of the depth (z16) and the colour stream `pick` accepts; a
    `CameraError` naming what is there when one is missing or the colour format is not one
    this reader converts."""
    found: dict[Any, tuple[Any, Any]] = {}
    every = []
    for sensor in device.query_sensors():
        for p in sensor.get_stream_profiles():
            if not p.is_video_stream_profile():
                continue
            every.append(p)
            kind = p.stream_type()
            wanted = kind == rs.stream.color or (kind == rs.stream.depth and p.format() == rs.format.z16)
            if wanted and kind not in found and pick(kind, p):
                found[kind] = (sensor, p)
    for kind, what in ((rs.stream.depth, "depth (z16)"), (rs.stream.color, "colour")):
        if kind not in found:
            raise CameraError(f"{source} has no {what} stream (it holds: "
                              f"{describe_profiles(every)}); slam needs depth and colour")
    fmt = _format(found[rs.stream.color][1])
    if fmt not in COLOUR_CONVERSIONS:
        raise CameraError(f"{source}: colour stream format {fmt} is not supported (supported: "
                          f"{', '.join(COLOUR_CONVERSIONS)})")
    return found[rs.stream.depth], found[rs.stream.color]


def _info(rs: Any, device: Any, depth: tuple[Any, Any], colour: tuple[Any, Any],
          source: str) -> CameraInfo:
    def get(key: Any) -> str:
        return str(device.get_info(key)) if device.supports(key) else ""

    return CameraInfo(source=source, name=get(rs.camera_info.name),
                      serial=get(rs.camera_info.serial_number),
                      intrinsics=_intrinsics(colour[1]),
                      depth_unit_m=float(depth[0].as_depth_sensor().get_depth_scale()),
                      fps=float(colour[1].fps()),
                      aligned=not _registered(rs, depth[1], colour[1]))


def open_recording(path: Path, realtime: bool = True) -> RealSenseStream:
    """A RealSense recording (`.db3`, or `.bag` where the installed librealsense plays it),
    played at its own pace (`realtime`) or as fast as its frames are taken (every frame)."""
    rs = realsense()
    path = Path(path)
    if not path.is_file():
        raise CameraError(f"RealSense recording {path} does not exist")
    try:
        device = rs.context().load_device(str(path))
    except RuntimeError as exc:
        raise device_error(exc, f"cannot play {path}") from None
    device.as_playback().set_real_time(realtime)
    depth, colour = _profiles(rs, device, lambda kind, p: True, str(path))
    return RealSenseStream(rs, device, [depth, colour],
                           _info(rs, device, depth, colour, str(path)), realtime)


def _device(rs: Any, serial: str | None) -> Any:
    devices = list(rs.context().query_devices())
    serials = [str(d.get_info(rs.camera_info.serial_number)) for d in devices]
    which = "" if serial is None else f" with serial {serial}"
    if not devices:
        raise CameraError(f"no RealSense camera{which} is connected (librealsense sees no "
                          "device); plug one into a USB 3 port, or play a recording with "
                          "--camera realsense:FILE.db3")
    if serial is None:
        return devices[0]
    if serial not in serials:
        raise CameraError(f"no RealSense camera with serial {serial} is connected "
                          f"(connected: {', '.join(serials)})")
    return devices[serials.index(serial)]


def open_camera(serial: str | None, request: StreamRequest) -> RealSenseStream:
    """A connected camera (the first one, or the one with `serial`) streaming depth (z16)
    and colour (rgb8) at `request`. Only a real device runs this function."""
    rs = realsense()
    device = _device(rs, serial)
    serial = str(device.get_info(rs.camera_info.serial_number))
    label = f"RealSense {device.get_info(rs.camera_info.name)} {serial}"
    check_request({"depth (z16)": offered(device, rs.stream.depth, rs.format.z16),
                   "colour (rgb8)": offered(device, rs.stream.color, rs.format.rgb8)},
                  request, label)

    def asked(kind: Any, p: Any) -> bool:
        v = p.as_video_stream_profile()
        return ((v.width(), v.height(), p.fps()) == (request.width, request.height, request.fps)
                and (kind == rs.stream.depth or p.format() == rs.format.rgb8))

    depth, colour = _profiles(rs, device, asked, label)
    return RealSenseStream(rs, device, [depth, colour],
                           _info(rs, device, depth, colour, f"realsense:{serial}"), True)
