"""What a run reports and keeps when stopped: a stop keeps every frame done (and resumes
exactly), a stop during the final refinement resumes to "no frame left" + refinement, a
finished run is left alone (unless forced), and every phase has a known total."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slamcore.config import DecoderChoice, build_config, run_label
from slamcore.formats.trajectory import read_tum
from slamcore.workflows.progress import (
    FIRST_FRAME_STAGE,
    KERNEL_STAGE,
    REFINE_STAGE,
    ProgressEvent,
)
from slamcore.workflows.run.slam import SlamJob, default_run_dir, run_job


def _cfg(*extra: str):  # type: ignore[no-untyped-def]
    return build_config("tiny", overrides=["system.threads=1", *extra])


@pytest.mark.slow
def test_a_stop_keeps_every_frame_done_and_resumes_exactly(tiny_sequence: Path,
                                                           tmp_path: Path) -> None:
    cfg = _cfg()
    full = run_job(SlamJob(tiny_sequence, tmp_path / "full", cfg, "slam"))
    events: list[ProgressEvent] = []
    stop = SlamJob(tiny_sequence, tmp_path / "part", cfg, "slam",
                   should_stop=lambda: sum(e.stage == "slam" and e.done > 0 for e in events) >= 8)
    first = run_job(stop, events.append)
    assert not first.finished and first.saved_frames == 8  # frame 8 is no checkpoint frame
    assert len(read_tum(tmp_path / "part" / "poses.tum")) == 8
    resumed: list[ProgressEvent] = []
    rest = run_job(SlamJob(tiny_sequence, tmp_path / "part", cfg, "slam"), resumed.append)
    start = next(e for e in resumed if e.stage == "slam")
    assert (start.done, start.total, start.message) == (8, 12, "resuming at frame 8")
    assert rest.finished and full.finished
    a, b = (read_tum(p / "poses.tum") for p in (full.run, rest.run))
    assert np.array_equal(a.timestamps, b.timestamps) and np.array_equal(a.poses, b.poses)


@pytest.mark.slow
def test_every_phase_has_a_known_total(tiny_sequence: Path, tmp_path: Path) -> None:
    events: list[ProgressEvent] = []
    run_job(SlamJob(tiny_sequence, tmp_path / "run", _cfg("mapping.final_iterations=20"),
                    "slam"), events.append)
    stages = [e.stage if e.done else f"{e.stage} start" for e in events]
    # kernels, the frame bar at 0/12, the first frame's iterations, then the frames
    assert stages.index(f"{KERNEL_STAGE} start") < stages.index("slam start") < \
        stages.index(FIRST_FRAME_STAGE) < stages.index("slam")
    for stage, total in ((KERNEL_STAGE, 1), (FIRST_FRAME_STAGE, 30), ("slam", 12),
                         (REFINE_STAGE, 20)):
        mine = [e for e in events if e.stage == stage]
        assert all(e.total == total for e in mine), stage
        assert mine[-1].done == total, stage
    frames = [e for e in events if e.stage == "slam" and e.done > 0]
    # the bar's checkpoint claim: never more than the frames done, all of them at the end
    assert all(0 <= e.saved <= e.done for e in frames) and frames[-1].saved == 12


@pytest.mark.slow
def test_a_stop_during_refinement_resumes_to_refining(tiny_sequence: Path,
                                                      tmp_path: Path) -> None:
    cfg = _cfg("mapping.final_iterations=30")
    run = tmp_path / "run"
    seen: list[ProgressEvent] = []
    job = SlamJob(tiny_sequence, run, cfg, "slam",
                  should_stop=lambda: any(e.stage == REFINE_STAGE and e.done >= 10 for e in seen))
    stopped = run_job(job, seen.append)
    assert stopped.refine_interrupted and not stopped.finished and stopped.saved_frames == 12
    events: list[ProgressEvent] = []
    done = run_job(SlamJob(tiny_sequence, run, cfg, "slam"), events.append)
    frame = [e for e in events if e.stage == "slam"]
    assert len(frame) == 1 and (frame[0].done, frame[0].total) == (12, 12)
    assert frame[0].message == "no frame left"
    assert [e.done for e in events if e.stage == REFINE_STAGE][-1] == 30
    assert done.finished and done.refine_s > 0


@pytest.mark.slow
def test_a_finished_run_is_left_alone_unless_forced(tiny_sequence: Path, tmp_path: Path) -> None:
    cfg = _cfg()
    run = tmp_path / "run"
    first = run_job(SlamJob(tiny_sequence, run, cfg, "slam"))
    stamps = {p.name: p.stat().st_mtime_ns for p in run.iterdir()}
    again = run_job(SlamJob(tiny_sequence, run, cfg, "slam"))
    assert again.already_complete and again.written == () and again.frames == 12
    assert again.ate_rmse_m == pytest.approx(first.ate_rmse_m, rel=1e-6)  # from poses.tum
    assert {p.name: p.stat().st_mtime_ns for p in run.iterdir()} == stamps
    forced = run_job(SlamJob(tiny_sequence, run, cfg, "slam", force=True))
    assert forced.finished and not forced.already_complete and forced.frames == 12
    assert any(p.stat().st_mtime_ns != stamps[p.name] for p in run.iterdir())


def test_default_run_folder_names_preset_and_decoder(tiny_sequence: Path) -> None:
    def name(preset: str, choice: DecoderChoice | None = None) -> str:
        cfg = build_config(preset, decoder=choice)
        return run_label(cfg.field.decoder, preset=cfg.preset)

    assert name("tiny") == "tiny-relu"
    assert name("quick", DecoderChoice("swish-selu-mish")) == "quick-swish-selu-mish"
    assert name("quick", DecoderChoice("relu", hidden=64)) == "quick-relu-h64"
    assert name("quick", DecoderChoice("relu", layers=3, color_hidden=16)) == \
        "quick-relu-h32x16-l3"
    path = default_run_dir(tiny_sequence, build_config("tiny", decoder=DecoderChoice("mish")))
    assert path == Path("slam-out") / tiny_sequence.name / "tiny-mish"
