"""What `slam run`, `slam map` and `slam track` are asked to do (`SlamJob`) and what they
report (`SlamSummary`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from slamcore.config import SlamConfig
from slamcore.slam.system import Mode
from slamcore.workflows.run.camera import CameraRun, CaptureOutcome


@dataclass(frozen=True)
class SlamJob:
    """What to run. `poses` (MAP mode): "gt" or a run folder whose poses.tum to use."""

    sequence: Path
    run: Path
    cfg: SlamConfig
    mode: Mode | str
    poses: str = "gt"
    stop_after: int | None = None  # process at most this many frames now (then stop, resumable)
    #: Polled after each frame and refinement iteration: True stops the job at that point,
    #: with a checkpoint of every frame (and refinement iteration) done (the CLI's Ctrl-C).
    should_stop: Callable[[], bool] | None = None
    force: bool = False  # run a finished run folder again from its first frame
    allow_changes: bool = False  # resume with settings other than the run's (recorded)
    #: A camera to read instead of `sequence` (workflows/run/camera.py; SLAM mode only).
    camera: CameraRun | None = None


@dataclass(frozen=True)
class SlamSummary:
    run: Path
    frames: int
    lost: int
    skipped: int
    dropped: int
    duration_s: float
    fps: float
    device: str
    ate_rmse_m: float | None
    finished: bool
    written: tuple[Path, ...]
    refine_s: float = 0.0  # the final refinement's wall time (not in duration_s or fps)
    first_frame_s: float = 0.0  # the first frame's seconds, its initial mapping included (in
    #: duration_s too)
    fps_after_first: float = math.nan  # the rate of the frames after it
    ate_before_refine_m: float | None = None  # ATE of the frame loop's poses (before refine_s)
    already_complete: bool = False  # the run folder was finished: nothing was done or written
    saved_frames: int = 0  # frames the run folder's checkpoint holds
    refine_interrupted: bool = False  # stopped during the final refinement (saved part-way)
    refine_done: int = 0  # final-refinement iterations done (saved, when interrupted)
    refine_total: int = 0  # final-refinement iterations in all (0: none)
    refine_resumed_at: int = 0  # the iteration this job resumed the refinement at (0: start)
    #: The smoother's largest move of a camera centre (m); None when the trajectory was not
    #: smoothed (`smoothing.enabled` off, MAP mode, or not finished).
    smoothed_max_m: float | None = None
    ate_before_smoothing_m: float | None = None  # ATE of the poses the smoother started from
    capture: CaptureOutcome | None = None  # a camera run's capture (None: a sequence's run)
