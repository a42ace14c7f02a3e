"""`slam run --camera realsense[:SERIAL] | realsense:FILE`: the camera a run reads, its
stand-in for a prepared sequence (`CameraSource`: intrinsics and depth units from the
device, bounds from the first frame, no ground truth), and the recording of the frames the
run processed as a prepared sequence (`SequenceRecorder`, written by a background thread
so the frame loop does not wait for PNG encoding).

Convention: a camera's first frame sits at the identity pose (c2w, OpenCV axes); the scene
box is its points padded as `slam prepare` pads a recording without poses, so a run on the
camera and a run on the same frames prepared first start from the same field.
"""

from __future__ import annotations

import hashlib
import logging
import queue
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from slamcore.checkpoint import Manifest
from slamcore.config import SlamConfig
from slamcore.data.frame import Frame
from slamcore.data.meta import PreprocessRecord, SequenceMeta, bounds_tuple
from slamcore.data.preprocess import NO_GT_PADDING, first_frame_bounds
from slamcore.data.realsense.recording import camera_frame, is_realsense_recording
from slamcore.data.realsense.stream import (
    CameraFrame,
    CameraInfo,
    RealSenseStream,
    StreamRequest,
    open_camera,
    open_recording,
)
from slamcore.data.sequence import Sequence, write_sequence
from slamcore.errors import CameraError, ConfigError, DataError, RunFolderError, SlamError
from slamcore.formats.trajectory import Trajectory
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.workflows.run.feed import CaptureFeed
from slamcore.workflows.run.inputs import working_size

log = logging.getLogger(__name__)

#: The camera kinds `--camera` takes.
CAMERAS = ("realsense",)
#: The recording of a run's frames, inside the run folder (`--record` without a path).
RECORD_FOLDER = "sequence"


@dataclass(frozen=True)
class CameraSpec:
    """`--camera realsense[:SERIAL]` (a live camera) or `realsense:FILE` (a recording)."""

    serial: str | None = None
    file: Path | None = None

    @property
    def live(self) -> bool:
        return self.file is None

    @property
    def name(self) -> str:
        """The default run folder's sequence name: realsense[-SERIAL] or the file's stem."""
        if self.file is not None:
            return self.file.stem
        return "realsense" + (f"-{self.serial}" if self.serial else "")


def parse_camera(text: str) -> CameraSpec:
    """A `--camera` value: a path (a `.db3`/`.bag` suffix, a path separator, or an existing
    file) after `realsense:` is a recording, anything else a serial number."""
    kind, _, rest = text.partition(":")
    if kind not in CAMERAS:
        raise ConfigError(f"--camera must be realsense, realsense:SERIAL or realsense:FILE, "
                          f"got '{text}'")
    if not rest:
        return CameraSpec()
    path = Path(rest)
    if path.suffix.lower() in (".db3", ".bag") or "/" in rest or path.is_file():
        return CameraSpec(file=path)
    return CameraSpec(serial=rest)


@dataclass
class CameraRun:
    """An opened camera (not streaming yet) and what the run does with it: `realtime`
    (frames at the camera's pace, late ones dropped) or every frame of a recording;
    `record` the prepared sequence to write the processed frames to (None: none)."""

    spec: CameraSpec
    stream: RealSenseStream
    realtime: bool
    record: Path | None = None
    _feeds: list[CaptureFeed] = field(default_factory=list)

    @property
    def info(self) -> CameraInfo:
        return self.stream.info

    def end_capture(self) -> None:
        """End the capture at the frame being processed (safe in a signal handler: it only
        sets flags); the run then finishes with the frames it processed."""
        for feed in self._feeds:
            feed.request_stop("Ctrl-C")


def open_camera_run(spec: CameraSpec, cfg: SlamConfig, realtime: bool,
                    record: Path | None, force: bool = False) -> CameraRun:
    """Open the camera or the recording (every error a user can meet is raised here, before
    a run folder is written); `realtime` False plays a recording as fast as it is read."""
    if record is not None and record.exists() and not force:
        raise DataError(f"--record {record} exists; choose another folder, or pass --force "
                        "to replace it")
    if spec.live and not realtime:
        raise ConfigError("--offline plays a recording as fast as it is processed; a live "
                          "camera runs at its own rate (leave --offline out)")
    if spec.file is not None:
        if spec.file.is_file() and not is_realsense_recording(spec.file):
            raise CameraError(f"{spec.file} is not a RealSense recording (no librealsense "
                              "/device_0/... topics); a ROS bag is prepared with "
                              "`slam prepare` first")
        stream = open_recording(spec.file, realtime)
    else:
        c = cfg.camera
        stream = open_camera(spec.serial, StreamRequest(c.width, c.height, c.fps))
    return CameraRun(spec, stream, realtime, record)


@dataclass(frozen=True)
class CameraSource:
    """A camera run's stand-in for the prepared sequence (`feed.RunSource`): the working
    intrinsics, the first frame's bounds, no ground truth."""

    path: Path
    intrinsics: Intrinsics
    bounds: NDArray[np.float64]
    label: str

    @property
    def gt_poses(self) -> NDArray[np.float64] | None:
        return None

    def gt_trajectory(self) -> Trajectory | None:
        return None

    def fingerprint(self) -> str:
        """Of the source and the first frame's bounds (a run folder of another capture is
        not resumed by this one)."""
        text = f"{self.label} {np.asarray(self.bounds).tolist()}"
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def working_intrinsics(intr: Intrinsics, cfg: SlamConfig) -> Intrinsics:
    """The camera's intrinsics at the run's working resolution."""
    size = working_size(intr, cfg)
    return intr if size == (intr.width, intr.height) else intr.resized(*size)


def camera_source(camera: CameraRun, cfg: SlamConfig, first: CameraFrame) -> CameraSource:
    """The stand-in for a camera run whose first frame is `first`."""
    info = camera.info
    full = camera_frame(first, 0, info.depth_scale, info.intrinsics)
    bounds = np.asarray(bounds_tuple(first_frame_bounds(full, info.intrinsics)),
                        dtype=np.float64)
    intr = working_intrinsics(info.intrinsics, cfg)
    label = info.source if camera.spec.file is None else str(camera.spec.file.resolve())
    path = camera.record.resolve() if camera.record is not None else Path(label)
    return CameraSource(path, intr, bounds, label)


def recording_meta(info: CameraInfo, bounds: NDArray[np.float64], name: str) -> SequenceMeta:
    """sequence.json of a run's recording: the device's intrinsics and depth units, the
    first frame's bounds (as `slam prepare` records a recording without poses)."""
    return SequenceMeta(name=name, source_format="realsense", intrinsics=info.intrinsics,
                        depth_scale=info.depth_scale, n_frames=0,
                        bounds=bounds_tuple(bounds), source_path=info.source,
                        preprocessing=PreprocessRecord(bounds_source="first-frame",
                                                       bounds_padding=NO_GT_PADDING))


_END = None


class SequenceRecorder:
    """The frames a run takes, written in order as a prepared sequence at `out` by one
    background thread (`write_sequence`: the folder appears, complete, when `close` returns;
    an error while writing is raised there)."""

    def __init__(self, out: Path, meta: SequenceMeta) -> None:
        self.out, self.meta = Path(out), meta
        self._queue: queue.Queue[tuple[int, CameraFrame] | None] = queue.Queue()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._write, name="sequence-recorder",
                                        daemon=True)
        self._thread.start()

    def __call__(self, index: int, shot: CameraFrame) -> None:
        """Queue a frame; its depth conversion and encoding run on the recorder's thread."""
        self._queue.put((index, shot))

    def _frames(self) -> Iterator[Frame]:
        """The queued frames in order (colour kept 8-bit: written as the camera gave it)."""
        for index, shot in iter(self._queue.get, _END):
            depth = camera_frame(shot, index, self.meta.depth_scale, self.meta.intrinsics).depth
            yield Frame(index, shot.timestamp, shot.rgb, depth)  # type: ignore[arg-type]

    def _write(self) -> None:
        try:
            write_sequence(self.out, self.meta, self._frames())
        except Exception as exc:  # noqa: BLE001 (raised again by close(), in the job's thread)
            self._error = exc
            while self._queue.get() is not _END:  # drain: the frames have nowhere to go
                pass

    def close(self) -> Path:
        """Wait for every queued frame to be written; the sequence folder."""
        self._queue.put(_END)
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self.out


def check_new_run_folder(run: Path, force: bool) -> None:
    """A camera run starts a run folder of its own: an earlier one is replaced only with
    --force (a capture cannot resume another one)."""
    if (Path(run) / "manifest.json").is_file() and not force:
        raise RunFolderError(f"{run} holds an earlier run; a camera run starts a new run "
                             "folder: choose another -o, or pass --force to replace it")


@dataclass(frozen=True)
class CaptureOutcome:
    """How a camera run's capture went: why it ended, the rate the camera's frames arrived
    at, and the recording of the processed frames (None: not recorded)."""

    ended: str
    camera_fps: float
    record: Path | None


class CaptureState:
    """A started capture: the feed, the run's stand-in source, the recorder."""

    def __init__(self, camera: CameraRun, feed: CaptureFeed, source: CameraSource,
                 recorder: SequenceRecorder | None) -> None:
        self.camera, self.feed, self.source, self.recorder = camera, feed, source, recorder
        self.record_path: Path | None = None
        camera._feeds[:] = [feed]

    def record(self) -> dict[str, Any]:
        """The manifest's `camera` entry: the device, its intrinsics and depth units."""
        return {**self.camera.info.record(), "realtime": self.camera.realtime,
                "record": None if self.camera.record is None else str(self.camera.record)}

    def finish(self, manifest: Manifest) -> list[Path]:
        """End the capture and the recording; the manifest then names the recording as the
        run's sequence (so `slam mesh`, `slam eval` and a resume read it)."""
        self.feed.close()
        if self.recorder is None:
            return []
        self.record_path = self.recorder.close()
        self.recorder = None
        manifest.sequence = str(self.record_path.resolve())
        manifest.fingerprint = Sequence(self.record_path).fingerprint()
        return [self.record_path]

    def close(self) -> None:
        self.feed.close()
        if self.recorder is not None:  # the job failed: keep what was processed
            try:
                self.recorder.close()
            except SlamError as exc:
                log.warning("the recording %s was not written: %s", self.recorder.out, exc)
            self.recorder = None

    def outcome(self) -> CaptureOutcome:
        return CaptureOutcome(self.feed.ended, self.feed.camera_fps, self.record_path)


def start_capture(camera: CameraRun, cfg: SlamConfig) -> CaptureState:
    """Start streaming and wait for the first frame (it places the field), then the
    recorder (when asked for) beside the feed."""
    info = camera.info
    feed = CaptureFeed(camera.stream, working_intrinsics(info.intrinsics, cfg),
                       camera.realtime).start()
    try:
        source = camera_source(camera, cfg, feed.first())
        recorder = None
        if camera.record is not None:
            name = camera.spec.name
            recorder = SequenceRecorder(camera.record, recording_meta(info, source.bounds, name))
            feed.sink = recorder
    except BaseException:
        feed.close()
        raise
    return CaptureState(camera, feed, source, recorder)
