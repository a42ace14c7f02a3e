"""Held-out frames (`mapping.holdout_every`): tracked, never mapped nor keyframes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slamcore.config import build_config
from slamcore.errors import ConfigError
from slamcore.formats.trajectory import read_tum
from slamcore.slam.keyframes import KeyframeStore
from slamcore.slam.mapper import Mapper
from slamcore.slam.system import is_held_out
from slamcore.workflows.run.slam import SlamJob, run_job


def test_every_nth_frame_is_held_out() -> None:
    assert [i for i in range(10) if is_held_out(i, 3)] == [2, 5, 8]
    assert not any(is_held_out(i, 0) for i in range(10))
    with pytest.raises(ConfigError, match="holdout_every"):
        build_config("tiny", overrides=["mapping.holdout_every=1"])


@pytest.mark.slow
def test_held_out_pixels_never_reach_mapping(tiny_sequence: Path, tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[int] = []
    keyframes: list[int] = []
    for name in ("initialise", "optimise"):
        original = getattr(Mapper, name)

        def spy(self, frame, *args, _original=original, **kw):  # type: ignore[no-untyped-def]
            seen.append(frame.index)
            return _original(self, frame, *args, **kw)

        monkeypatch.setattr(Mapper, name, spy)
    add = KeyframeStore.add

    def add_spy(self, frame_id, *args):  # type: ignore[no-untyped-def]
        keyframes.append(frame_id)
        return add(self, frame_id, *args)

    monkeypatch.setattr(KeyframeStore, "add", add_spy)
    cfg = build_config("tiny", overrides=["mapping.holdout_every=3", "mapping.map_every=2",
                                          "mapping.keyframe_every=2"])
    summary = run_job(SlamJob(tiny_sequence, tmp_path / "run", cfg, "slam"))
    held = {2, 5, 8, 11}
    assert summary.frames == 12 and len(read_tum(tmp_path / "run" / "poses.tum")) == 12
    assert seen and not held & set(seen) and not held & set(keyframes)
    # the cadence counts training frames only: every 2nd of 0 1 3 4 6 7 9 10 is mapped
    assert seen == [0, 3, 6, 9]
    with np.load(tmp_path / "run" / "keyframes.npz") as kf:
        assert set(kf["frame_ids"].tolist()) == set(keyframes) == {0, 3, 6, 9}


@pytest.mark.slow
def test_eval_scores_training_and_held_out_views(tiny_sequence: Path, tmp_path: Path) -> None:
    from slamcore.config import EvalConfig
    from slamcore.formats.jsonfile import read_json_object
    from slamcore.workflows.evaluate.evaluate import evaluate_run

    run = tmp_path / "run"
    cfg = build_config("tiny", overrides=["mapping.holdout_every=4"])
    run_job(SlamJob(tiny_sequence, run, cfg, "slam"))
    report = evaluate_run(run, EvalConfig(n_views=0, samples=2000, cull="none",
                                          view_stride=2))
    data = read_json_object(report.metrics_path, "metrics")
    views = {v["split"]: v for v in data["detail"]["views"]}
    assert views["holdout"]["frames"] == [3, 7, 11]
    assert set(views["train"]["frames"]) == set(range(12)) - {3, 7, 11}
    assert data["holdout_psnr_db"] == views["holdout"]["psnr_db"]
    assert 5 < data["psnr_db"] < 60 and 0 < data["ssim"] <= 1
    assert "PSNR" in report.table
    phase = data["detail"]["eval_phases"]["views"]  # the rendering is timed as a phase
    assert phase["wall_s"] > 0 and phase["cpu_s"] > 0
