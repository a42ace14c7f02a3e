"""The Ctrl-C handler: it only queues its notice, which the display prints at the next event
(printing inside the handler could land in the middle of a console write and be lost)."""

from __future__ import annotations

import io
import signal
import sys
from pathlib import Path

import pytest
from rich.console import Console

from cli import progress
from cli.progress import Display, progress_bar, stop_on_interrupt
from slamcore.workflows.progress import REFINE_STAGE, ProgressEvent


@pytest.fixture
def notices(monkeypatch: pytest.MonkeyPatch) -> io.StringIO:
    """What the Ctrl-C handler's notices print (the console of cli.progress)."""
    sink = io.StringIO()
    monkeypatch.setattr(progress, "console", Console(file=sink, force_terminal=False))
    return sink


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT")
def test_first_ctrl_c_is_queued_and_printed_at_the_next_event(notices: io.StringIO) -> None:
    sink = notices
    with progress_bar(Console(file=io.StringIO(), force_terminal=False)) as bar:
        display = Display(bar, "run")
        display(ProgressEvent(stage="slam", done=1, total=10))
        with stop_on_interrupt(display) as stop:
            signal.raise_signal(signal.SIGINT)
            assert stop.requested
            assert sink.getvalue() == ""  # nothing written from inside the handler
            display(ProgressEvent(stage="slam", done=2, total=10))
            assert "Ctrl-C: stopping after this frame and saving a checkpoint" in sink.getvalue()
            with pytest.raises(KeyboardInterrupt):
                signal.raise_signal(signal.SIGINT)
    assert sink.getvalue().count("Ctrl-C:") == 1


def test_a_notice_still_pending_when_the_job_ends_is_printed(notices: io.StringIO) -> None:
    sink = notices
    with progress_bar(Console(file=io.StringIO(), force_terminal=False)) as bar:
        display = Display(bar, "run")
        with stop_on_interrupt(display):
            signal.raise_signal(signal.SIGINT)
        assert "Ctrl-C: stopping (Ctrl-C again to quit at once)" in sink.getvalue()


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT")
def test_ctrl_c_during_the_refinement_says_what_its_checkpoint_holds(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path, notices: io.StringIO) -> None:
    from cli import stages
    from slamcore.config import build_config
    from slamcore.workflows.run.slam import SlamJob

    sink, lines = notices, io.StringIO()
    monkeypatch.setattr(stages, "console", Console(file=sink, force_terminal=False, width=300))
    with progress_bar(Console(file=lines, force_terminal=False, width=300)) as bar:
        display = Display(bar, "run")
        display(ProgressEvent(stage="slam", done=12, total=12, saved=12))
        display(ProgressEvent(stage=REFINE_STAGE, done=40, total=100, saved=40,
                              message="resuming the final refinement at iteration 40 of 100"))
        display(ProgressEvent(stage=REFINE_STAGE, done=50, total=100, loss=0.5, saved=47))
        with stop_on_interrupt(display):
            signal.raise_signal(signal.SIGINT)
            display(ProgressEvent(stage=REFINE_STAGE, done=51, total=100, loss=0.5, saved=51))
    assert "Ctrl-C: stopping after this refinement iteration and saving it" in sink.getvalue()
    printed = lines.getvalue().splitlines()
    assert printed[-2].startswith("refine 40/100  resuming the final refinement at iteration 40")
    assert printed[-1].startswith("refine 50/100 (") and printed[-1].endswith("saved 47")
    stages._interrupted(SlamJob(tmp_path, tmp_path / "run", build_config("tiny"), "slam"),
                        display)
    assert ("holds frames 0..11 (of 12) and the final refinement to iteration 51 of 100; run "
            "the same command again to resume" in " ".join(sink.getvalue().split()))


def test_a_stage_without_a_total_prints_a_plain_line_every_interval(
        monkeypatch: pytest.MonkeyPatch) -> None:
    lines = io.StringIO()
    monkeypatch.setattr(progress, "UNBOUNDED_LINE_S", 0.0)  # every event is past the interval
    with progress_bar(Console(file=lines, force_terminal=False)) as bar:
        display = Display(bar, "run")
        for done in range(4):  # a camera's frames: no total
            display(ProgressEvent(stage="slam", done=done, total=0))
    printed = [ln for ln in lines.getvalue().splitlines() if ln.startswith("run")]
    assert [ln.split("(")[0].strip() for ln in printed] == ["run", "run 1", "run 2", "run 3"]


def test_without_the_interval_passed_a_stage_without_a_total_stays_quiet() -> None:
    lines = io.StringIO()
    with progress_bar(Console(file=lines, force_terminal=False)) as bar:
        display = Display(bar, "run")
        for done in range(4):  # all within the first 10 s
            display(ProgressEvent(stage="slam", done=done, total=0))
    assert [ln for ln in lines.getvalue().splitlines() if ln.startswith("run")] == ["run"]
