"""The per-frame loop of `slam run`, `slam map` and `slam track`: each frame read ahead,
processed, checkpointed on schedule and reported, at the camera's rate in a live run
(`LiveClock`)."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import torch

from slamcore.checkpoint import Manifest, RunFolder
from slamcore.data.prefetch import FramePrefetcher
from slamcore.data.sequence import Sequence
from slamcore.errors import EvaluationError
from slamcore.eval.trajectory import ate
from slamcore.formats.trajectory import Trajectory
from slamcore.slam.frames import FrameTensors
from slamcore.slam.system import FrameReport, Mode, SlamSystem
from slamcore.utils.atomic import BackgroundWrites, atomic_write_bytes
from slamcore.workflows.progress import ProgressCallback, ProgressEvent
from slamcore.workflows.run.job import SlamJob
from slamcore.workflows.run.loop_state import LoopState, loop_fps, save_checkpoint
from slamcore.workflows.run.observers import FrameEvent, Observers

log = logging.getLogger(__name__)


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


def trajectory_ate(est: Trajectory | None, seq: Sequence) -> float:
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
             seq: Sequence) -> None:
    """Tell the observers of a processed frame; their time counts in the frame rate."""
    if not watch or report is None or loop.frame is None:
        return
    start = time.perf_counter()
    watch.frame(FrameEvent(loop.frame, report, system, seq))
    loop.elapsed_s += time.perf_counter() - start


def frame_loop(job: SlamJob, seq: Sequence, system: SlamSystem, known: np.ndarray | None,
               loop: LoopState, run: RunFolder, manifest: Manifest, device: torch.device,
               progress: ProgressCallback, watch: Observers) -> list[Path]:
    """The frames still to do (all, or `stop_after`, or until `should_stop`); checkpoints on
    schedule, after the last frame and when stopped early. Returns what the last save wrote."""
    written: list[Path] = []
    budget = job.stop_after if job.stop_after is not None else len(seq)
    live = job.cfg.realtime.enabled and not job.cfg.realtime.offline
    clock = LiveClock(seq.timestamps) if live else None
    left = len(seq) - loop.next_frame
    progress(ProgressEvent(stage=Mode(job.mode).value, done=loop.next_frame, total=len(seq),
                           saved=loop.saved, message="no frame left" if left == 0 else
                           (f"resuming at frame {loop.next_frame}" if loop.next_frame else "")))
    watch.start(seq)
    with FramePrefetcher(seq) as frames, BackgroundWrites() as writes:
        write = writes.write if job.cfg.system.background_writes else atomic_write_bytes
        while loop.next_frame < len(seq) and budget > 0:
            if clock is not None and system.counters.processed > 0:  # the clock starts after
                newest = clock.advance(loop.next_frame)
                loop.dropped += newest - loop.next_frame
                loop.next_frame = newest  # the first frame's initial mapping
            report = _step(frames, system, known, loop, device)
            budget -= 1
            if report is not None and (_checkpoint_due(system, report) or
                                       loop.next_frame == len(seq)):
                written, loop.saved = save_checkpoint(run, manifest, system, loop, False, write), \
                    loop.next_frame
            _emit(progress, job, seq, system, loop, report)
            _observe(watch, loop, report, system, seq)
            if job.should_stop is not None and job.should_stop():
                break
        if loop.saved < loop.next_frame:  # stopped early: keep every frame done
            written, loop.saved = save_checkpoint(run, manifest, system, loop, False, write), \
                loop.next_frame
    return written  # on disk: leaving BackgroundWrites waited for every write


def _step(frames: FramePrefetcher, system: SlamSystem, known: np.ndarray | None,
          loop: LoopState, device: torch.device) -> FrameReport | None:
    """Process the next frame (read ahead by `frames`: the wait for it counts in the frame's
    time); frames with no valid depth are skipped, not fatal."""
    i = loop.next_frame
    start = time.perf_counter()
    frame = frames.frame(i)
    loop.next_frame += 1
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


def _emit(progress: ProgressCallback, job: SlamJob, seq: Sequence, system: SlamSystem,
          loop: LoopState, report: FrameReport | None) -> None:
    loss = float("nan")
    if report is not None and report.track is not None:
        loss = report.track.loss
    elif report is not None:
        loss = report.map_loss
    mapped = report is not None and report.mapped
    ate = trajectory_ate(system.frame_trajectory(), seq) if mapped else float("nan")
    progress(ProgressEvent(stage=Mode(job.mode).value, done=loop.next_frame, total=len(seq),
                           loss=loss, fps=loop_fps(loop), ate_m=ate, lost=system.counters.lost,
                           saved=loop.saved))
