"""The final refinement checkpointed part-way (refine.pt): a stop or a kill during it resumes
at the saved iteration and ends bit-identical to an uninterrupted run (one thread)."""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch

from slamcore.config import SlamConfig, build_config
from slamcore.errors import SlamError
from slamcore.formats.trajectory import read_tum
from slamcore.workflows.progress import REFINE_STAGE, ProgressEvent
from slamcore.workflows.run.slam import SlamJob, SlamSummary, run_job

ITERATIONS = 23  # not a multiple of the pose-update interval (5): stops land mid-block


def _cfg(*extra: str) -> SlamConfig:
    return build_config("tiny", overrides=["system.threads=1",
                                           f"mapping.final_iterations={ITERATIONS}", *extra])


class _StopAt:
    """`should_stop` that asks to stop after refinement iteration `k` (0: before it). After
    the last frame's event it is polled by the frame loop, once before the refinement, then
    after each iteration. `seen` records the refine events."""

    def __init__(self, k: int) -> None:
        self.k, self.polls, self.seen = k, -1, list[ProgressEvent]()

    def progress(self, ev: ProgressEvent) -> None:
        if ev.stage == REFINE_STAGE:
            self.seen.append(ev)
        elif ev.stage == "slam" and ev.done == ev.total and self.polls < 0:  # the last frame
            self.polls = 0

    def __call__(self) -> bool:
        if self.polls < 0:
            return False
        self.polls += 1
        return self.polls >= self.k + 2


def _assert_same_result(a: Path, b: Path) -> None:
    np.testing.assert_array_equal(read_tum(a / "poses.tum").poses, read_tum(b / "poses.tum").poses)
    fa, fb = (torch.load(p / "field.pt", weights_only=True) for p in (a, b))
    assert fa.keys() == fb.keys()
    assert all(torch.equal(fa[k], fb[k]) for k in fa), [k for k in fa if not torch.equal(fa[k], fb[k])]


@pytest.fixture(scope="module")
def uninterrupted(tiny_sequence: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("full") / "run"
    assert run_job(SlamJob(tiny_sequence, run, _cfg(), "slam")).finished
    return run


def _stopped(tiny_sequence: Path, run: Path, k: int, cfg: SlamConfig) -> SlamSummary:
    stop = _StopAt(k)
    summary = run_job(SlamJob(tiny_sequence, run, cfg, "slam", should_stop=stop), stop.progress)
    assert stop.seen[-1].saved == k  # the display is told what the checkpoint holds
    return summary


@pytest.mark.slow
def test_a_stop_during_the_refinement_resumes_there_bit_identically(
        tiny_sequence: Path, tmp_path: Path, uninterrupted: Path) -> None:
    run = tmp_path / "run"
    first = _stopped(tiny_sequence, run, 7, _cfg("system.refine_checkpoint_s=1e9"))
    assert not first.finished and first.refine_interrupted
    assert (first.refine_done, first.refine_total, first.saved_frames) == (7, ITERATIONS, 12)
    assert run / "refine.pt" in first.written
    assert run / "poses_before_refinement.tum" in first.written  # written before it began
    assert not json.loads((run / "manifest.json").read_text())["progress"]["finished"]
    before = torch.load(run / "refine.pt", weights_only=True)["refine_s"]
    events: list[ProgressEvent] = []
    rest = run_job(SlamJob(tiny_sequence, run, _cfg(), "slam"), events.append)
    assert rest.finished and rest.refine_resumed_at == 7
    # refine_s: the first session's seconds up to iteration 7, plus this session's
    assert rest.refine_s > before > 0
    assert json.loads((run / "timing.json").read_text())["refine_s"] == rest.refine_s
    start = next(ev for ev in events if ev.stage == REFINE_STAGE)
    assert (start.done, start.total, start.saved) == (7, ITERATIONS, 7)
    assert start.message == f"resuming the final refinement at iteration 7 of {ITERATIONS}"
    assert [ev.done for ev in events if ev.stage == REFINE_STAGE][-1] == ITERATIONS
    assert not (run / "refine.pt").exists()  # a finished run keeps no part-way checkpoint
    _assert_same_result(run, uninterrupted)


def _killer(at: int) -> Callable[[ProgressEvent], None]:
    """A progress callback that dies (as a second Ctrl-C does) at the first refinement event
    at or after iteration `at` (events come every 10 iterations and after each save)."""

    def progress(ev: ProgressEvent) -> None:
        if ev.stage == REFINE_STAGE and ev.done >= at:
            raise KeyboardInterrupt

    return progress


@pytest.mark.slow
@pytest.mark.parametrize(("every_s", "resumed_at"), [(0, 13), (1e9, 0)])
def test_a_kill_resumes_from_the_last_periodic_checkpoint(
        tiny_sequence: Path, tmp_path: Path, uninterrupted: Path, every_s: float,
        resumed_at: int) -> None:
    """Killed (without a save on exit) at iteration 13 (or 20, the next event, when no save
    is due): with a checkpoint after every iteration the resume starts at 13; with none due
    yet, at the start."""
    run = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        run_job(SlamJob(tiny_sequence, run, _cfg(f"system.refine_checkpoint_s={every_s}"),
                        "slam"), _killer(13))
    assert (run / "refine.pt").exists() == (resumed_at > 0)
    rest = run_job(SlamJob(tiny_sequence, run, _cfg(), "slam"))
    assert rest.finished and rest.refine_resumed_at == resumed_at
    _assert_same_result(run, uninterrupted)


@pytest.mark.slow
def test_a_refine_checkpoint_of_other_settings_is_not_continued(
        tiny_sequence: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    run = tmp_path / "run"
    _stopped(tiny_sequence, run, 4, _cfg())
    other = _cfg("mapping.final_lr_end=0.5")
    with caplog.at_level(logging.WARNING):
        rest = run_job(SlamJob(tiny_sequence, run, other, "slam", allow_changes=True))
    assert rest.finished and rest.refine_resumed_at == 0
    assert "refine.pt was saved with other settings (mapping.final_lr_end)" in caplog.text


@pytest.mark.slow
def test_a_refine_checkpoint_of_other_frames_is_not_continued(
        tiny_sequence: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    run = tmp_path / "run"
    _stopped(tiny_sequence, run, 4, _cfg())
    saved = torch.load(run / "refine.pt", weights_only=True)
    saved["frames_done"] -= 1  # as if saved after another last frame
    torch.save(saved, run / "refine.pt")
    with caplog.at_level(logging.WARNING):
        rest = run_job(SlamJob(tiny_sequence, run, _cfg(), "slam"))
    assert rest.finished and rest.refine_resumed_at == 0
    assert "refine.pt was saved with other frames" in caplog.text


@pytest.mark.slow
def test_force_discards_a_refine_checkpoint(tiny_sequence: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    _stopped(tiny_sequence, run, 4, _cfg())
    stop = _StopAt(0)  # stopped again before the refinement starts
    summary = run_job(SlamJob(tiny_sequence, run, _cfg(), "slam", force=True, should_stop=stop),
                      stop.progress)
    assert summary.refine_interrupted and summary.refine_done == 0 and not stop.seen
    assert not (run / "refine.pt").exists()


def test_refine_checkpoint_interval_is_validated() -> None:
    with pytest.raises(SlamError, match="system.refine_checkpoint_s"):
        _cfg("system.refine_checkpoint_s=-1")


@pytest.mark.slow
def test_a_stop_resumes_bit_identically_on_the_refinements_own_pose_schedule(
        tiny_sequence: Path, tmp_path: Path) -> None:
    """Pose steps every 2 iterations on a falling rate (the kind of refinement realtime-tum
    runs): a stop after iteration 7, between two pose steps, resumes to the uninterrupted
    result."""
    extra = ("mapping.final_pose_update_every=2", "mapping.final_pose_lr_end=0.05")
    full = tmp_path / "full"
    assert run_job(SlamJob(tiny_sequence, full, _cfg(*extra), "slam")).finished
    run = tmp_path / "run"
    _stopped(tiny_sequence, run, 7, _cfg("system.refine_checkpoint_s=1e9", *extra))
    assert run_job(SlamJob(tiny_sequence, run, _cfg(*extra), "slam")).finished
    _assert_same_result(run, full)
