"""The final refinement of `slam run` / `slam map` (mapping.final_iterations, after the last
frame): timed apart from the frames, and checkpointed part-way, so that a kill or a Ctrl-C
during it loses at most `system.refine_checkpoint_s` of it and a resume continues it exactly.

The part-way checkpoint is refine.pt beside the last frame's state.pt, which it continues
(field, map optimiser, generator, the refinement's poses and iteration); `discard` removes it
when the run finishes or starts over.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch

from slamcore.checkpoint import RunFolder, unsafe_changes
from slamcore.config import to_dict
from slamcore.slam.mapper import Refinement
from slamcore.slam.system import SlamSystem
from slamcore.workflows.progress import REFINE_STAGE, ProgressCallback, ProgressEvent

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RefineOutcome:
    """What the final refinement did in one job: `done` of `total` iterations (all of them
    when `finished`); `resumed_at` the iteration its checkpoint held when the job started (0:
    from the start); `seconds` its wall time over every session (in an earlier one, up to the
    iteration its checkpoint held); `written` the checkpoint a stop left."""

    finished: bool
    done: int = 0
    total: int = 0
    resumed_at: int = 0
    seconds: float = 0.0
    written: tuple[Path, ...] = ()


class _Stopped(Exception):
    """Raised inside the refinement's step callback when the job is asked to stop."""


@dataclass
class _Checkpoints:
    """refine.pt of one run folder, written every `every_s` seconds of refinement."""

    run: RunFolder
    system: SlamSystem
    refinement: Refinement
    every_s: float
    seconds_before: float = 0.0  # refinement time of earlier sessions (from the checkpoint)
    start: float = 0.0  # perf_counter when this session's iterations began
    last: float = 0.0  # perf_counter of the last save
    saved: int = 0  # the iteration refine.pt holds

    def seconds(self) -> float:
        return self.seconds_before + time.perf_counter() - self.start

    def due(self) -> bool:
        return time.perf_counter() - self.last >= self.every_s

    def save(self) -> Path:
        """Atomically, like every file of the run folder (a kill leaves the previous one)."""
        path = self.run.save_tensors(RunFolder.REFINE, {
            "system": self.system.refine_state(self.refinement),
            "frames_done": self.system.counters.processed, "refine_s": self.seconds(),
            "config": json.dumps(to_dict(self.system.cfg), sort_keys=True)})
        self.saved, self.last = self.refinement.done, time.perf_counter()
        return path

    def resume(self, device: torch.device) -> None:
        """Continue from refine.pt when it continues this run's last frame checkpoint with
        the same settings; otherwise warn and leave the refinement at its start."""
        path = self.run.file(RunFolder.REFINE)
        if not path.is_file():
            return
        saved = self.run.load_tensors(RunFolder.REFINE, device)
        changed = unsafe_changes(json.loads(saved["config"]), to_dict(self.system.cfg))
        if (changed or saved["frames_done"] != self.system.counters.processed
                or not self.system.load_refine_state(self.refinement, saved["system"])):
            why = f"other settings ({', '.join(changed[:4])})" if changed else "other frames"
            log.warning("%s was saved with %s: the final refinement starts over", path, why)
            return
        self.saved, self.seconds_before = self.refinement.done, float(saved["refine_s"])


def discard(run: RunFolder) -> None:
    """Remove the refinement's part-way checkpoint (the run finished, or starts over)."""
    run.file(RunFolder.REFINE).unlink(missing_ok=True)


def refine_job(system: SlamSystem, run: RunFolder, device: torch.device,
               progress: ProgressCallback,
               should_stop: Callable[[], bool] | None = None) -> RefineOutcome:
    """Run the final refinement, from refine.pt when it holds part of it. `should_stop`,
    polled after each iteration, stops it there with a checkpoint of every iteration done."""
    refinement = system.refinement()
    if refinement is None:
        return RefineOutcome(True)
    total = refinement.iterations
    marks = _Checkpoints(run, system, refinement, system.cfg.system.refine_checkpoint_s)
    marks.resume(device)
    resumed = refinement.done
    if should_stop is not None and should_stop():  # asked during the last frame
        return RefineOutcome(False, resumed, total, resumed, marks.seconds_before)
    message = f"resuming the final refinement at iteration {resumed} of {total}" if resumed else ""
    if resumed:
        log.info("%s: %s", run.path, message)
    progress(ProgressEvent(stage=REFINE_STAGE, done=resumed, total=total, message=message,
                           saved=marks.saved))
    marks.start = marks.last = time.perf_counter()

    def on_step(done: int, loss: torch.Tensor) -> None:
        stop = done < total and should_stop is not None and should_stop()
        saving = done < total and (stop or marks.due())
        if saving:
            marks.save()
        if saving or done % 10 == 0 or done == total:  # reading the loss synchronises a GPU
            progress(ProgressEvent(stage=REFINE_STAGE, done=done, total=total,
                                   loss=float(loss), saved=marks.saved))
        if stop:
            raise _Stopped

    try:
        system.refine(on_step, refinement)
    except _Stopped:
        return RefineOutcome(False, refinement.done, total, resumed, marks.seconds(),
                             (run.file(RunFolder.REFINE),))
    return RefineOutcome(True, total, total, resumed, marks.seconds())
