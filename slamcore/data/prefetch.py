"""Reading the next frame of a sequence while the current one is processed.

Decoding a 640x480 PNG pair and resizing it takes about 14 ms on this project's 2-core
machine, a fifth of a real-time frame. OpenCV's decoder releases the GIL, so a reader
thread overlaps that work with tracking and mapping, as a camera driver delivers frames
while the last one is processed. The frames are exactly those of `Sequence.frame`, and a
frame that cannot be read raises its error when it is asked for, not before.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from types import TracebackType

from slamcore.data.frame import Frame
from slamcore.data.sequence import Sequence


class FramePrefetcher:
    """`frame(i)` returns `sequence.frame(i)` and starts reading frame i + 1. Use as a
    context manager (or call `close`): leaving it waits for a read in flight."""

    def __init__(self, sequence: Sequence) -> None:
        self.sequence = sequence
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="frame-reader")
        self._next: tuple[int, Future[Frame]] | None = None

    def frame(self, i: int) -> Frame:
        pending, self._next = self._next, None
        if pending is not None and pending[0] == i:
            result = pending[1]
        else:  # first call, or a jump (a live clock dropped frames): read this one now
            if pending is not None:
                pending[1].cancel()
            result = self._pool.submit(self.sequence.frame, i)
        if i + 1 < len(self.sequence):
            self._next = (i + 1, self._pool.submit(self.sequence.frame, i + 1))
        return result.result()

    def close(self) -> None:
        if self._next is not None:
            self._next[1].cancel()
            self._next = None
        self._pool.shutdown(wait=True)

    def __enter__(self) -> FramePrefetcher:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
