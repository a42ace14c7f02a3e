"""The per-frame loop of `slam run`, `slam map` and `slam track`: each frame taken from its
feed (workflows/run/feed.py: a prepared sequence read ahead, or a camera), processed,
checkpointed on schedule and reported."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from slamcore.checkpoint import Manifest, RunFolder
from slamcore.errors import EvaluationError
from slamcore.eval.trajectory import ate
from slamcore.formats.trajectory import Trajectory
from slamcore.slam.frames import FrameTensors
from slamcore.slam.system import FrameReport, Mode, SlamSystem
from slamcore.utils.atomic import BackgroundWrites, atomic_write_bytes
from slamcore.workflows.progress import ProgressCallback, ProgressEvent
from slamcore.workflows.run.feed import Arrival, FrameFeed, RunSource
from slamcore.workflows.run.job import SlamJob
from slamcore.workflows.run.loop_state import LoopState, loop_fps, save_checkpoint
from slamcore.workflows.run.observers import FrameEvent, Observers

log = logging.getLogger(__name__)


def trajectory_ate(est: Trajectory | None, seq: RunSource) -> float:
    """ATE RMSE of `est` (rigid alignment, eval.trajectory.ate) against GT; NaN without ground
    truth, with fewer than 3 estimated poses, or when too few of them match it."""
    gt = seq.gt_trajectory()
    if gt is None or est is None or len(est) < 3:
        return float("nan")
    try:
        result = ate(gt, est)
    except EvaluationError:
        return float("nan")
    return result.rmse


def _checkpoint_due(system: SlamSystem, report: FrameReport) -> bool:
    """After every `system.checkpoint_every`-th mapping step (the first frame's included)."""
    if not report.mapped:
        return False
    step = (system.counters.processed - 1) // system.cfg.mapping.map_every
    return step % system.cfg.system.checkpoint_every == 0


def _pose_tensor(poses: np.ndarray | None, i: int, device: torch.device) -> torch.Tensor | None:
    if poses is None or not np.isfinite(poses[i]).all():
        return None
    return torch.from_numpy(poses[i]).to(device, torch.float32)


def _observe(watch: Observers, loop: LoopState, report: FrameReport | None, system: SlamSystem,
             seq: RunSource) -> None:
    """Tell the observers of a processed frame; their time counts in the frame rate."""
    if not watch or report is None or loop.frame is None:
        return
    start = time.perf_counter()
    watch.frame(FrameEvent(loop.frame, report, system, seq))
    loop.elapsed_s += time.perf_counter() - start


@dataclass(frozen=True)
class Frames:
    """Where a job's frames come from: `feed`, with `source` (a prepared sequence or a
    camera's stand-in) describing them; `total` frames in all (0: unknown, a camera)."""

    feed: FrameFeed
    source: RunSource
    total: int


def frame_loop(job: SlamJob, frames: Frames, system: SlamSystem, known: np.ndarray | None,
               loop: LoopState, run: RunFolder, manifest: Manifest, device: torch.device,
               progress: ProgressCallback, watch: Observers) -> tuple[list[Path], bool]:
    """The frames still to do (all, or `stop_after`, or until `should_stop`); checkpoints on
    schedule, after the last frame and when stopped early. Returns what the last save wrote
    and whether the feed ended (every frame it had was taken)."""
    written: list[Path] = []
    budget = job.stop_after
    total, seq, feed = frames.total, frames.source, frames.feed
    left = total - loop.next_frame
    progress(ProgressEvent(stage=Mode(job.mode).value, done=loop.next_frame, total=total,
                           saved=loop.saved, message="no frame left" if total and left == 0 else
                           (f"resuming at frame {loop.next_frame}" if loop.next_frame else "")))
    watch.start(seq)
    ended = False
    with BackgroundWrites() as writes:
        write = writes.write if job.cfg.system.background_writes else atomic_write_bytes
        while budget is None or budget > 0:
            arrival = feed.take(system.counters.processed > 0)  # a live clock starts after
            if arrival is None:  # the first frame's initial mapping
                ended = True
                break
            loop.dropped += arrival.dropped
            report = _step(arrival, system, known, loop, device)
            budget = None if budget is None else budget - 1
            if report is not None and (_checkpoint_due(system, report) or
                                       loop.next_frame == total):
                written, loop.saved = save_checkpoint(run, manifest, system, loop, False, write), \
                    loop.next_frame
            _emit(progress, job, frames, system, loop, report)
            _observe(watch, loop, report, system, seq)
            if job.should_stop is not None and job.should_stop():
                break
        if loop.saved < loop.next_frame:  # stopped early: keep every frame done
            written, loop.saved = save_checkpoint(run, manifest, system, loop, False, write), \
                loop.next_frame
    return written, ended  # on disk: leaving BackgroundWrites waited for every write


def _step(arrival: Arrival, system: SlamSystem, known: np.ndarray | None, loop: LoopState,
          device: torch.device) -> FrameReport | None:
    """Process the frame that arrived (read ahead by the feed: the wait for it counts in the
    frame's time); frames with no valid depth are skipped, not fatal."""
    i = arrival.index
    start = time.perf_counter()
    frame = arrival.load()
    loop.next_frame = i + 1
    loop.frame = frame
    if not (frame.depth > 0).any():
        log.warning("frame %d has no valid depth: skipped", i)
        system.counters.skipped += 1
        return None
    pose = _pose_tensor(known, i, device)
    if system.mode == Mode.MAP and pose is None:
        log.warning("frame %d has no valid pose: skipped", i)
        system.counters.skipped += 1
        return None
    report = system.process(FrameTensors.from_frame(frame, device), pose)
    if device.type != "cpu":
        torch.cuda.synchronize(device)
    seconds = time.perf_counter() - start
    if loop.frames_timed == 0:
        loop.first_frame_s = seconds
    loop.elapsed_s += seconds
    loop.frames_timed += 1
    return report


def _emit(progress: ProgressCallback, job: SlamJob, frames: Frames, system: SlamSystem,
          loop: LoopState, report: FrameReport | None) -> None:
    loss = float("nan")
    if report is not None and report.track is not None:
        loss = report.track.loss
    elif report is not None:
        loss = report.map_loss
    mapped = report is not None and report.mapped
    ate = trajectory_ate(system.frame_trajectory(), frames.source) if mapped else float("nan")
    progress(ProgressEvent(stage=Mode(job.mode).value, done=loop.next_frame, total=frames.total,
                           loss=loss, fps=loop_fps(loop), ate_m=ate, lost=system.counters.lost,
                           saved=loop.saved, dropped=loop.dropped,
                           camera_fps=frames.feed.camera_fps))
