"""evaluate_files / evaluate_run / compare_runs on a synthetic run folder."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from slamcore.config import EvalConfig
from slamcore.data.meta import SequenceMeta, write_meta
from slamcore.errors import EvaluationError, FormatError, RunFolderError
from slamcore.eval.depth import look_at
from slamcore.formats.ply import read_ply, write_ply
from slamcore.formats.trajectory import Trajectory, write_tum
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.workflows.evaluate.evaluate import compare_runs, evaluate_files, evaluate_run
from tests.eval.eval_meshes import moved, room, scaled

CFG = EvalConfig(samples=20_000, n_views=6, view_size=40, view_focal=25.0, cull_max_cameras=8)
HEADLINE = {"ate_rmse_m", "accuracy_m", "completion_m", "completion_ratio", "depth_l1_m", "fps",
            "duration_s"}


def circle_trajectory(n: int = 40) -> Trajectory:
    """Cameras on a circle inside the room, looking outwards at the walls."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    origins = np.stack([0.5 * np.cos(a), 0.4 * np.sin(a), np.full(n, 1.2)], axis=1)
    targets = np.stack([3 * np.cos(a), 3 * np.sin(a), np.full(n, 0.9)], axis=1)
    return Trajectory(timestamps=10.0 + np.arange(n) / 30.0, poses=look_at(origins, targets))


def make_sequence(root: Path) -> Path:
    seq = root / "seq"
    seq.mkdir()
    intr = Intrinsics(width=64, height=48, fx=40.0, fy=40.0, cx=31.5, cy=23.5)
    write_meta(seq / "sequence.json", SequenceMeta(
        name="room", source_format="synthetic", intrinsics=intr, depth_scale=1000.0,
        n_frames=40, bounds=((-2.0, -1.5, 0.0), (2.0, 1.5, 2.5)), has_gt=True,
        has_gt_mesh=True))
    write_tum(seq / "groundtruth.tum", circle_trajectory())
    write_ply(seq / "gt_mesh.ply", room())
    return seq


def make_run(root: Path, seq: Path, name: str, noise: float, offset: float) -> Path:
    run = root / name
    run.mkdir()
    (run / "manifest.json").write_text(json.dumps({"sequence": str(seq)}))
    gt = circle_trajectory()
    poses = gt.poses.copy()
    poses[:, :3, 3] += np.random.default_rng(0).normal(scale=noise, size=(len(gt), 3))
    write_tum(run / "poses.tum", Trajectory(gt.timestamps, poses))
    write_ply(run / "mesh.ply", moved(room(), (0.0, 0.0, offset)))
    (run / "timing.json").write_text(json.dumps({"device": "cpu (test)", "frames": 40,
                                                 "duration_s": 20.0}))
    return run


@pytest.mark.slow
def test_evaluate_run_writes_every_headline_metric_and_the_pictures(tmp_path: Path) -> None:
    run = make_run(tmp_path, make_sequence(tmp_path), "run", noise=0.01, offset=0.01)
    report = evaluate_run(run, CFG)
    data = json.loads((run / "metrics.json").read_text())
    assert HEADLINE <= set(data)
    assert data["fps"] == pytest.approx(2.0) and data["duration_s"] == 20.0
    assert 0.005 < data["ate_rmse_m"] < 0.02
    assert 0.01 < data["accuracy_m"] < 0.035 and data["completion_ratio"] > 95
    assert 0.0 < data["depth_l1_m"] < 0.2  # heavy-tailed: grazing rays on the raised floor
    rec = data["detail"]["reconstruction"]
    assert rec["cull"] == "occlusion" and rec["cull_cameras"] == 8
    assert data["detail"]["timing"]["device"] == "cpu (test)"
    names = {p.name for p in report.written}
    assert {"metrics.json", "trajectory_topdown.png", "trajectory_error.png", "mesh_error.ply",
            "mesh_error.png"} <= names
    assert all(p.stat().st_size > 0 for p in report.written)
    assert read_ply(run / "mesh_error.ply").colors is not None
    assert "ATE RMSE [cm]" in report.table and "occlusion" in report.table


@pytest.mark.slow
def test_compare_runs_ranks_the_better_run(tmp_path: Path) -> None:
    seq = make_sequence(tmp_path)
    good = make_run(tmp_path, seq, "good", noise=0.005, offset=0.005)
    bad = make_run(tmp_path, seq, "bad", noise=0.05, offset=0.04)
    cfg = EvalConfig(**{**CFG.__dict__, "n_views": 0, "cull": "frustum"})
    result = compare_runs([good, bad], tmp_path / "cmp", cfg)
    rows = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert [r["run"] for r in rows] == ["good", "bad"]
    assert rows[0]["ate_rmse_m"] < rows[1]["ate_rmse_m"]
    assert rows[0]["accuracy_m"] < rows[1]["accuracy_m"]
    assert "depth_l1_m" not in rows[0]
    good_line = next(line for line in result.table.splitlines() if line.startswith("| good"))
    assert good_line.count("**") >= 4  # best accuracy, completion, ATE in bold
    assert {p.name for p in result.written} == {"compare.md", "compare.json",
                                                "compare_bars.png", "compare_normalised.png"}


@pytest.mark.slow
def test_trajectory_only_and_mesh_only(tmp_path: Path) -> None:
    seq = make_sequence(tmp_path)
    run = make_run(tmp_path, seq, "run", noise=0.01, offset=0.0)
    only_traj = evaluate_files(None, None, run / "poses.tum", seq / "groundtruth.tum", CFG,
                               tmp_path / "t")
    data = json.loads(only_traj.metrics_path.read_text())
    assert "ate_rmse_m" in data and "accuracy_m" not in data
    only_mesh = evaluate_files(run / "mesh.ply", seq / "gt_mesh.ply", None, None, CFG,
                               tmp_path / "m")
    data = json.loads(only_mesh.metrics_path.read_text())
    assert "accuracy_m" in data and "ate_rmse_m" not in data
    assert data["depth_l1_m"] == 0.0  # the run's mesh is the ground truth here
    assert data["detail"]["reconstruction"]["cull"] == "none"  # no cameras given


def test_bad_inputs_name_the_file(tmp_path: Path) -> None:
    seq = make_sequence(tmp_path)
    with pytest.raises(FormatError, match="nowhere.ply"):
        evaluate_files(tmp_path / "nowhere.ply", seq / "gt_mesh.ply", None, None, CFG, tmp_path)
    write_ply(tmp_path / "mm.ply", scaled(room(), 1000.0))
    with pytest.raises(EvaluationError, match="mm.ply .*different units"):
        evaluate_files(tmp_path / "mm.ply", seq / "gt_mesh.ply", None, None, CFG, tmp_path)
    late = circle_trajectory()
    write_tum(tmp_path / "late.tum", Trajectory(late.timestamps + 500, late.poses))
    with pytest.raises(EvaluationError, match="late.tum"):
        evaluate_files(None, None, tmp_path / "late.tum", seq / "groundtruth.tum", CFG, tmp_path)
    with pytest.raises(EvaluationError, match="nothing to evaluate"):
        evaluate_files(None, None, None, None, CFG, tmp_path)
    with pytest.raises(RunFolderError, match="manifest.json"):
        (tmp_path / "empty_run").mkdir()
        evaluate_run(tmp_path / "empty_run", CFG)
    with pytest.raises(RunFolderError, match="does not exist"):
        evaluate_run(tmp_path / "no_run", CFG)
