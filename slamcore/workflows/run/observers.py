"""Observers of the frame loop: what a live viewer (or any other watcher) is told after each
processed frame. The loop calls `notify` once per frame and `close` once; observers never
steer the job.

Convention: poses c2w 4x4 in metres (OpenCV camera axes), world frame of the run.
"""

from __future__ import annotations

from collections.abc import Sequence as Seq
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from slamcore.data.frame import Frame
from slamcore.slam.system import FrameReport, SlamSystem
from slamcore.workflows.run.feed import RunSource


@dataclass(frozen=True)
class FrameEvent:
    """One processed frame, with the system as it stands after it.

    Shape: the frame's rgb (H, W, 3) in [0, 1] and depth (H, W) metres.
    """

    frame: Frame
    report: FrameReport
    system: SlamSystem
    sequence: RunSource


class FrameObserver(Protocol):
    def start(self, sequence: RunSource) -> None:
        """Before the first frame (ground truth, intrinsics, bounds are known)."""
        ...

    def frame(self, event: FrameEvent) -> None:
        """After each processed frame."""
        ...

    def close(self) -> None:
        """After the job (finished or stopped)."""
        ...


class Observers:
    """A fan-out to several observers (none: every call is a no-op)."""

    def __init__(self, observers: Seq[FrameObserver] = ()) -> None:
        self.observers = tuple(observers)

    def start(self, sequence: RunSource) -> None:
        for o in self.observers:
            o.start(sequence)

    def frame(self, event: FrameEvent) -> None:
        for o in self.observers:
            o.frame(event)

    def close(self) -> None:
        for o in self.observers:
            o.close()

    def __bool__(self) -> bool:
        return bool(self.observers)


def camera_centres(poses: NDArray[np.float64]) -> NDArray[np.float64]:
    """Shape: (N, 4, 4) -> (N, 3) of the finite poses."""
    finite = np.isfinite(poses).all(axis=(1, 2))
    return poses[finite, :3, 3]
