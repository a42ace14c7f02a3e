"""Progress events the workflows emit; the CLI renders them (the library never prints)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

#: `ProgressEvent.stage` of the final refinement after the last frame (frame events carry the
#: job's mode: slam, map or track).
REFINE_STAGE = "refine"
#: `ProgressEvent.stage` of loading (on a machine's first run: compiling) the C++ kernel.
KERNEL_STAGE = "kernel"
#: `ProgressEvent.stage` of the first frame's mapping iterations (before any frame is done).
FIRST_FRAME_STAGE = "first-frame"
#: `ProgressEvent.stage` of an evaluation's phases (`done` of `total` phases, `message` the
#: phase starting now: loading, culling, sampling, depth views, plots).
EVAL_STAGE = "eval"


@dataclass
class Phases:
    """Announces the phases of a job as one stage: `start(message)` when a phase begins
    (done = phases finished so far), `end()` after the last one."""

    progress: Callable[[ProgressEvent], None]
    total: int
    stage: str = EVAL_STAGE
    done: int = 0

    def start(self, message: str) -> None:
        self.progress(ProgressEvent(stage=self.stage, done=min(self.done, self.total),
                                    total=self.total, message=message))
        self.done += 1

    def end(self, message: str = "done") -> None:
        self.progress(ProgressEvent(stage=self.stage, done=self.total, total=self.total,
                                    message=message))


@dataclass(frozen=True)
class ProgressEvent:
    """One step of a long job. `total` may be 0 when unknown. Any stage name is allowed (a
    display shows one bar per stage, labelled by `message` when given); `saved` is the
    number of frames the run folder's last checkpoint holds, or in the refinement stage the
    iterations its part-way checkpoint holds (-1: neither)."""

    stage: str
    done: int
    total: int
    loss: float = float("nan")
    fps: float = float("nan")
    ate_m: float = float("nan")
    lost: int = 0
    message: str = ""
    saved: int = -1
    dropped: int = 0  # frames dropped so far (a live run: they arrived during another)
    camera_fps: float = float("nan")  # the rate a camera's frames arrive at


ProgressCallback = Callable[[ProgressEvent], None]


def no_progress(_: ProgressEvent) -> None:
    """The default callback: report nothing."""
