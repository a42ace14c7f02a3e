"""Rendering the workflows' progress events: rich bars on a terminal, plain lines otherwise,
and Ctrl-C turned into a clean stop at the next frame.

Only light imports here: `slam --help` must not load torch (tests/cli/test_help.py).
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from types import FrameType

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
)

from cli.common import console, literal
from slamcore.workflows.progress import (
    FIRST_FRAME_STAGE,
    KERNEL_STAGE,
    REFINE_STAGE,
    ProgressEvent,
)

#: Labels of the stages the SLAM workflow emits (others are labelled by their name).
LABELS = {KERNEL_STAGE: "kernels", FIRST_FRAME_STAGE: "first frame", REFINE_STAGE: "refine"}
#: Frame stages (a job's mode) get the frame bar's extra fields.
FRAME_STAGES = ("slam", "map", "track")


def progress_bar(con: Console = console) -> Progress:
    return Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("{task.fields[info]}"), TimeElapsedColumn(), console=con,
                    transient=False, disable=not con.is_terminal)


#: Seconds between the plain lines of a stage without a total (a camera's frames).
UNBOUNDED_LINE_S = 10.0


@dataclass
class _Stage:
    task: TaskID
    start: float
    last_line: int = 0  # the tenth of the total last printed as a plain line
    done: bool = False
    last_time: float = 0.0  # when a stage without a total last printed a plain line


@dataclass
class Display:
    """One bar per stage (frames, first-frame mapping, kernel load, refinement, or any
    stage a workflow emits, such as the evaluation's phases). When the console is not a
    terminal, one plain line when a stage starts, at each tenth of it, and when it ends; a
    stage without a total (a camera's frames) prints one every `UNBOUNDED_LINE_S` seconds.

    The frame bar shows the last checkpoint (`saved N`): a kill loses the frames after it;
    the refinement bar the iteration its checkpoint holds, the same way. The frame bar's ATE
    is the running one, before the final refinement (`ATE so far`)."""

    bar: Progress
    label: str = "run"
    stages: dict[str, _Stage] = field(default_factory=dict)
    last_ate: float = math.nan
    frame: int = 0
    saved: int = -1
    total: int = 0
    stage_now: str = ""
    refine_saved: int = 0  # the final-refinement iteration its checkpoint holds
    refine_total: int = 0
    pending: list[str] = field(default_factory=list)  # notices queued by a signal handler

    def __call__(self, ev: ProgressEvent) -> None:
        self.flush_notices()
        self.stage_now = ev.stage
        info = self._info(ev)
        name = self.label if ev.stage in FRAME_STAGES else LABELS.get(ev.stage, ev.stage)
        stage = self.stages.get(ev.stage)
        total = ev.total or None
        tenth = int(10 * ev.done / ev.total) if ev.total else 0
        created = stage is None
        if stage is None:  # a stage resumed part-way prints its next tenth, not this one
            now = time.perf_counter()
            stage = _Stage(self.bar.add_task(name, total=total, info=info), now,
                           last_line=tenth, last_time=now)
            self.stages[ev.stage] = stage
            self._line(name, ev, info, start=True)
        self.bar.update(stage.task, completed=ev.done, total=total, info=info)
        if stage.done:
            return
        if ev.total and ev.done >= ev.total:
            stage.done = True
            self._line(name, ev, info, start=False, elapsed=time.perf_counter() - stage.start)
        elif tenth > stage.last_line:
            stage.last_line = tenth
            self._line(name, ev, info, start=False, elapsed=time.perf_counter() - stage.start)
        elif not (ev.total or created) and \
                time.perf_counter() - stage.last_time >= UNBOUNDED_LINE_S:
            stage.last_time = time.perf_counter()
            self._line(name, ev, info, start=False, elapsed=stage.last_time - stage.start)

    def notify(self, text: str) -> None:
        """Queue a line for the next event. A signal handler must not print itself: the
        signal can land inside a console write, whose buffer then swallows its line."""
        self.pending.append(text)

    def flush_notices(self) -> None:
        while self.pending:
            console.print(self.pending.pop(0), highlight=False, soft_wrap=True)

    def _info(self, ev: ProgressEvent) -> str:
        if ev.stage == REFINE_STAGE:
            self.refine_total, self.refine_saved = ev.total, max(ev.saved, 0)
        if ev.stage not in FRAME_STAGES:
            text = ev.message if math.isnan(ev.loss) else f"loss {ev.loss:.4g}"
            if ev.stage == REFINE_STAGE and self.refine_saved > 0:
                text = f"{text}  saved {self.refine_saved}".strip()
            return literal(text)
        self.frame, self.total = ev.done, ev.total
        if ev.saved >= 0:
            self.saved = ev.saved
        if not math.isnan(ev.ate_m):
            self.last_ate = ev.ate_m
        parts = [ev.message] if ev.message else []
        if not math.isnan(ev.loss):
            parts.append(f"loss {ev.loss:.4g}")
        if not math.isnan(ev.camera_fps):
            parts.append(f"camera {ev.camera_fps:.1f} fps")
        if not math.isnan(ev.fps):
            parts.append(f"{ev.fps:.2f} fps  lost {ev.lost}")
        if ev.dropped:
            parts.append(f"dropped {ev.dropped}")
        if not math.isnan(self.last_ate):
            parts.append(f"ATE so far {self.last_ate * 100:.2f} cm")
        if self.saved >= 0:
            parts.append(f"saved {self.saved}")
        return literal("  ".join(parts))

    def _line(self, name: str, ev: ProgressEvent, info: str, start: bool,
              elapsed: float = 0.0) -> None:
        if self.bar.live.console.is_terminal:
            return
        count = f" {ev.done}/{ev.total}" if ev.total else (f" {ev.done}" if ev.done else "")
        when = "" if start else f" ({elapsed:.1f} s)"
        self.bar.live.console.print(f"{literal(name)}{count}{when}  {info}".rstrip(),
                                    highlight=False, soft_wrap=True)


@dataclass
class StopRequest:
    """Set by the first Ctrl-C: the job stops after the current frame (or refinement step)
    and saves; a second Ctrl-C interrupts at once."""

    requested: bool = False

    def __call__(self) -> bool:
        return self.requested


@contextmanager
def stop_on_interrupt(display: Display,
                      end_capture: Callable[[], None] | None = None) -> Iterator[StopRequest]:
    """SIGINT handler for a job: the first Ctrl-C asks the job to stop cleanly, the second
    raises KeyboardInterrupt. With `end_capture` (a camera run) the first Ctrl-C ends the
    capture instead, and the run finishes as a finished run."""
    stop = StopRequest()
    previous = signal.getsignal(signal.SIGINT)
    capture = [end_capture] if end_capture is not None else []

    def handler(signum: int, frame: FrameType | None) -> None:
        if capture:
            capture.pop()()
            display.notify("[yellow]Ctrl-C:[/] capture ended; the run finishes with the "
                           "frames it processed (the final refinement, then its files; "
                           "Ctrl-C again stops and saves)")
            return
        if stop.requested:
            raise KeyboardInterrupt
        stop.requested = True
        what = "stopping"
        if display.stage_now in FRAME_STAGES or display.stage_now == FIRST_FRAME_STAGE:
            what = "stopping after this frame and saving a checkpoint"
        elif display.stage_now == REFINE_STAGE:
            what = "stopping after this refinement iteration and saving it"
        display.notify(f"[yellow]Ctrl-C:[/] {what} (Ctrl-C again to quit at once)")

    signal.signal(signal.SIGINT, handler)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, previous)
        display.flush_notices()
