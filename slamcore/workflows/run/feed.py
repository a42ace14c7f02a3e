"""Where the frame loop's frames come from: a prepared sequence (`SequenceFeed`: read ahead,
every frame, or at the frames' timestamps with the late ones dropped, `LiveClock`) or a
camera stream (`CaptureFeed`: a live RealSense or a recording played back). In real time a
frame that arrives while the previous one is processed is replaced by the next one and
counted as dropped; offline every frame is processed.

Convention: a feed's frames carry their index in the run (a camera's frames are numbered
in the order the run takes them, so the recording of a run holds frame k as its frame k).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from slamcore.data.frame import Frame
from slamcore.data.prefetch import FramePrefetcher
from slamcore.data.realsense.recording import camera_frame
from slamcore.data.realsense.stream import CameraFrame, RealSenseStream
from slamcore.data.sequence import Sequence
from slamcore.errors import CameraError
from slamcore.formats.trajectory import Trajectory
from slamcore.geometry.intrinsics import Intrinsics

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Arrival:
    """A frame to process: `load()` reads it (the frame loop times that as the frame's own
    work: a read ahead still in flight, a camera frame's alignment); `dropped` the frames
    dropped since the one taken before it."""

    index: int
    load: Callable[[], Frame]
    dropped: int = 0


class FrameFeed(Protocol):
    """What the frame loop takes its frames from."""

    def take(self, clock_running: bool) -> Arrival | None:
        """The next frame (None: the feed has ended). `clock_running` False: the first
        frame, whose initial mapping a live clock does not hold against the frames."""
        ...

    def close(self) -> None:
        ...

    @property
    def camera_fps(self) -> float:
        """The rate frames arrive at (NaN when not measured)."""
        ...


class RunSource(Protocol):
    """What a job needs of its input beside the frames: a prepared sequence, or a camera's
    stand-in (workflows/run/camera.py). Shape: bounds (2, 3) metres; gt_poses (N, 4, 4)."""

    @property
    def path(self) -> Path: ...

    @property
    def intrinsics(self) -> Intrinsics: ...

    @property
    def bounds(self) -> NDArray[np.float64]: ...

    @property
    def gt_poses(self) -> NDArray[np.float64] | None: ...

    def gt_trajectory(self) -> Trajectory | None: ...

    def fingerprint(self) -> str: ...


class LiveClock:
    """Frames arrive at their timestamps (a live camera): `advance` returns the newest frame
    that has arrived, so frames the system was too slow for are dropped, and waits when the
    system is ahead of the stream."""

    def __init__(self, timestamps: np.ndarray) -> None:
        self.timestamps = timestamps
        self._origin: tuple[float, float] | None = None

    def advance(self, i: int) -> int:
        """The frame to process after frame `i - 1`: `i` itself when it has not been missed
        (after waiting for it when it has not arrived yet), else the newest that has arrived.
        The first call starts the clock at frame `i` (one clock reading, so that call always
        returns `i`)."""
        wall = time.perf_counter()
        if self._origin is None:
            self._origin = (wall, float(self.timestamps[i]))
        wall0, stamp0 = self._origin
        now = stamp0 + wall - wall0
        newest = int(np.searchsorted(self.timestamps, now, side="right")) - 1
        if newest <= i:
            time.sleep(max(0.0, float(self.timestamps[i]) - now))
            return i
        return newest


class SequenceFeed:
    """A prepared sequence's frames from `start`, read ahead; `live`: at their timestamps
    (`LiveClock`), late ones dropped."""

    def __init__(self, seq: Sequence, start: int, live: bool) -> None:
        self.seq, self.next = seq, start
        self.clock = LiveClock(seq.timestamps) if live else None
        self.frames = FramePrefetcher(seq)

    @property
    def camera_fps(self) -> float:
        return float("nan")

    def take(self, clock_running: bool) -> Arrival | None:
        i, dropped = self.next, 0
        if i >= len(self.seq):
            return None
        if self.clock is not None and clock_running:  # the clock starts after the first
            newest = self.clock.advance(i)  # frame's initial mapping
            dropped, i = newest - i, newest
        self.next = i + 1
        return Arrival(i, lambda: self.frames.frame(i), dropped)

    def close(self) -> None:
        self.frames.close()


#: Called with each frame a capture feed hands out (its index in the run, as the camera gave it).
FrameSink = Callable[[int, CameraFrame], None]


class CaptureFeed:
    """Frames of a RealSense stream, read by a capture thread from `start()` on. Real time
    (`realtime`): the capture keeps only the newest frame; one replaced before it was taken
    is dropped (counted). Offline: the capture waits for each frame to be taken (a
    recording played as fast as it is processed). A stream that fails (a camera unplugged)
    ends the feed after the frames it delivered, with `ended` saying why."""

    def __init__(self, stream: RealSenseStream, size: Intrinsics, realtime: bool,
                 sink: FrameSink | None = None) -> None:
        self.stream, self.size, self.realtime, self.sink = stream, size, realtime, sink
        self._cond = threading.Condition()
        self._slot: list[Any] = []  # raw pairs waiting to be taken (at most one in real time)
        self._replaced = 0
        self._arrived = 0
        self._first_arrival = 0.0
        self._last_arrival = 0.0
        self._done = False
        self._taken = 0
        self._held: tuple[CameraFrame, int] | None = None
        self._stop_asked = False
        self.ended = ""  # why the capture ended ("" while running)
        self._thread = threading.Thread(target=self._capture, name="camera-capture",
                                        daemon=True)

    def start(self) -> CaptureFeed:
        self._thread.start()
        return self

    def __enter__(self) -> CaptureFeed:
        return self.start()

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    @property
    def camera_fps(self) -> float:
        span = self._last_arrival - self._first_arrival
        return (self._arrived - 1) / span if self._arrived > 1 and span > 0 else float("nan")

    def _capture(self) -> None:
        try:
            for raw in self.stream.raw_frames():
                self._arrive(raw)
            self._end(f"the end of {self.stream.info.source}" if self.stream.player
                      is not None else "the capture stopped")
        except CameraError as exc:
            log.warning("%s", exc)
            self._end(f"the camera stream failed: {exc}")

    def _arrive(self, raw: Any) -> None:
        with self._cond:
            now = time.perf_counter()
            self._first_arrival = self._first_arrival or now
            self._last_arrival, self._arrived = now, self._arrived + 1
            if self.realtime:
                self._replaced += len(self._slot)
                self._slot[:] = [raw]
            else:
                while self._slot and not self._done:
                    self._cond.wait(0.1)
                self._slot.append(raw)
            self._cond.notify_all()

    def _end(self, why: str) -> None:
        with self._cond:
            self.ended = self.ended or why
            self._done = True
            self._cond.notify_all()

    def stop(self, why: str = "Ctrl-C") -> None:
        """End the capture (any thread): the frame being processed is the last."""
        with self._cond:
            self.ended = self.ended or why
            self._done = True
            self._slot.clear()
            self._cond.notify_all()
        self.stream.stop()

    def request_stop(self, why: str) -> None:
        """`stop` for a signal handler: flags only (no lock), the capture thread ends at its
        next frame and `take` returns None from now on."""
        self.ended = self.ended or why
        self._stop_asked = True
        self.stream.stop()

    def first(self) -> CameraFrame:
        """Wait for the first frame and hold it for the first `take` (the run needs it to
        place its field before the frame loop starts); a `CameraError` when none comes."""
        raw = self._next_raw()
        if raw is None:
            raise CameraError(f"{self.stream.info.source} gave no frame ({self.ended})")
        shot = self.stream.convert(raw[0])
        self._held = (shot, raw[1])
        return shot

    def _next_raw(self) -> tuple[Any, int] | None:
        """The next raw pair and the frames dropped before it (None: the feed ended)."""
        with self._cond:
            while not self._slot and not self._done:
                self._cond.wait(0.1)
            if not self._slot:
                return None
            raw = self._slot.pop(0)
            dropped, self._replaced = self._replaced, 0
            self._cond.notify_all()
        return raw, dropped

    def take(self, clock_running: bool) -> Arrival | None:
        if self._stop_asked:
            return None
        shot: CameraFrame | None = None
        if self._held is not None:
            (shot, dropped), self._held = self._held, None
        else:
            raw = self._next_raw()
            if raw is None:
                return None
            pair, dropped = raw
        index, self._taken = self._taken, self._taken + 1

        def load() -> Frame:
            got = shot if shot is not None else self.stream.convert(pair)
            if self.sink is not None:
                self.sink(index, got)
            return camera_frame(got, index, self.stream.info.depth_scale, self.size)

        return Arrival(index, load, dropped)

    def close(self) -> None:
        self.stop(self.ended or "closed")
        self._thread.join(timeout=10)
