"""`slam eval`: run folders, files, --compare, and one red line for user errors."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.app import app
from slamcore.formats.ply import write_ply
from tests.eval.eval_meshes import room, scaled
from tests.eval.test_evaluate_workflow import make_run, make_sequence

FAST = ["--points", "5000", "--views", "3"]


def _invoke(*args: str):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(app, ["eval", *args], catch_exceptions=False)


def test_eval_run_folder_prints_table_and_paths(tmp_path: Path) -> None:
    run = make_run(tmp_path, make_sequence(tmp_path), "run", noise=0.01, offset=0.01)
    result = _invoke(str(run), *FAST, "--cull", "frustum", "--seed", "3")
    assert result.exit_code == 0, result.output
    assert "ATE RMSE [cm]" in result.output and "frustum" in result.output
    assert f"wrote {run / 'metrics.json'}" in result.output
    data = json.loads((run / "metrics.json").read_text())
    assert data["detail"]["reconstruction"]["n_points"] == 5000
    assert data["detail"]["reconstruction"]["seed"] == 3


def test_eval_files_with_output_path(tmp_path: Path) -> None:
    seq = make_sequence(tmp_path)
    run = make_run(tmp_path, seq, "run", noise=0.01, offset=0.0)
    out = tmp_path / "out" / "m.json"
    result = _invoke(str(run / "mesh.ply"), "--gt", str(seq / "gt_mesh.ply"),
                     "--traj", str(run / "poses.tum"), "--gt-traj", str(seq / "groundtruth.tum"),
                     "-o", str(out), "--sequence", str(seq), "--icp", *FAST)
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    assert {"ate_rmse_m", "accuracy_m", "depth_l1_m"} <= set(data)
    assert data["detail"]["reconstruction"]["cull"] == "occlusion"
    assert data["detail"]["reconstruction"]["icp_transform"] is not None
    assert (tmp_path / "out" / "mesh_error.png").exists()


def test_eval_mesh_alone_culled_by_a_sequence_with_ground_truth(tmp_path: Path) -> None:
    seq = make_sequence(tmp_path)  # it has groundtruth.tum, which must not demand --traj
    run = make_run(tmp_path, seq, "run", noise=0.01, offset=0.0)
    out = tmp_path / "mesh-only.json"
    result = _invoke(str(run / "mesh.ply"), "--gt", str(seq / "gt_mesh.ply"),
                     "--sequence", str(seq), "-o", str(out), *FAST)
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    assert "ate_rmse_m" not in data and data["accuracy_m"] is not None
    assert data["detail"]["reconstruction"]["cull"] == "occlusion"


@pytest.mark.slow
def test_eval_compare(tmp_path: Path) -> None:
    seq = make_sequence(tmp_path)
    runs = [make_run(tmp_path, seq, f"r{k}", noise=0.01 * (k + 1), offset=0.0) for k in range(2)]
    result = _invoke("--compare", *map(str, runs), "-o", str(tmp_path / "cmp"), *FAST)
    assert result.exit_code == 0, result.output
    assert "r0" in result.output and "r1" in result.output
    assert (tmp_path / "cmp" / "compare_bars.png").exists()


def test_user_errors_are_one_red_line(tmp_path: Path) -> None:
    seq = make_sequence(tmp_path)
    missing = _invoke(str(tmp_path / "nope.ply"), "--gt", str(seq / "gt_mesh.ply"))
    assert missing.exit_code == 1
    assert "nope.ply does not exist" in missing.output
    assert "Traceback" not in missing.output
    write_ply(tmp_path / "mm.ply", scaled(room(), 1000.0))
    units = _invoke(str(tmp_path / "mm.ply"), "--gt", str(seq / "gt_mesh.ply"), *FAST)
    assert units.exit_code == 1 and "different units" in units.output
    bad_cull = _invoke(str(tmp_path / "mm.ply"), "--gt", str(seq / "gt_mesh.ply"),
                       "--cull", "sideways")
    assert bad_cull.exit_code == 1 and "eval.cull" in bad_cull.output
    assert _invoke().exit_code == 1  # nothing to evaluate
    assert _invoke(str(tmp_path / "no_run_dir")).exit_code == 1


@pytest.mark.slow
def test_protocol_and_bare_mesh_through_a_real_slam_process(tmp_path: Path) -> None:
    """An unknown protocol is one red line and exit 1; a bare mesh (no cameras) says in the
    warning and in the table that nothing was culled and that --sequence fixes it; the table
    names the protocol, the extraction, the culling and the alignment."""
    import subprocess

    seq = make_sequence(tmp_path)
    slam = [sys.executable, "-c", "from cli.app import main; main()", "eval"]
    bad = subprocess.run([*slam, str(seq / "gt_mesh.ply"), "--gt", str(seq / "gt_mesh.ply"),
                          "--protocol", "nicer"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 1
    lines = [line for line in (bad.stdout + bad.stderr).splitlines() if line.strip()]
    assert len(lines) == 1 and "unknown protocol 'nicer'" in lines[0], lines
    assert "own, coslam" in lines[0]
    ok = subprocess.run([*slam, str(seq / "gt_mesh.ply"), "--gt", str(seq / "gt_mesh.ply"),
                         "-o", str(tmp_path / "bare.json"), *FAST], capture_output=True,
                        text=True, timeout=300)
    assert ok.returncode == 0, ok.stderr
    assert "--sequence SEQ" in ok.stderr  # the warning
    table = " ".join(ok.stdout.split())  # cells wrap at the terminal's width
    assert "no culling" in table and "--sequence SEQ" in table
    assert "protocol" in table and "own" in table and "alignment" in table
    assert "unknown (no gt_mesh.json beside the mesh)" in table
    data = json.loads((tmp_path / "bare.json").read_text())
    assert data["protocol"]["protocol"] == "own" and data["protocol"]["culling"] == "none"


def test_eval_run_without_a_mesh_says_to_mesh_it(tmp_path: Path) -> None:
    seq = make_sequence(tmp_path)
    run = make_run(tmp_path, seq, "run", noise=0.01, offset=0.0)
    (run / "mesh.ply").unlink()
    result = _invoke(str(run), *FAST)
    assert result.exit_code == 0, result.output
    assert "run `slam mesh" in " ".join(result.output.split())  # the warning and the table
    notes = json.loads((run / "metrics.json").read_text())["notes"]
    assert any(f"slam mesh {run}" in note for note in notes)


def test_coslam_protocol_from_the_command_line(tmp_path: Path) -> None:
    seq = make_sequence(tmp_path)
    run = make_run(tmp_path, seq, "run", noise=0.0, offset=0.01)
    result = _invoke(str(run), "--protocol", "coslam", "--points", "5000", "--views", "4",
                     "--set", "eval.view_size=60", "--set", "eval.view_focal=36")
    assert result.exit_code == 0, result.output
    data = json.loads((run / "metrics.json").read_text())
    p = data["protocol"]
    assert p["protocol"] == "coslam" and p["culling"] == "occlusion"
    assert p["cull_cameras"] == 20 and p["trajectory_cameras"] == 40  # every 2nd GT pose
    assert "ICP" in p["alignment"] and "0.1 m" in p["alignment"]
    icp = data["detail"]["reconstruction"]["icp_transform"]
    assert abs(icp[2][3] + 0.01) < 1e-6  # the 1 cm offset is taken out by the ICP
    assert (seq / "coslam" / "sampled_poses_4.npz").is_file()  # beside the fixed GT
    assert (seq / "coslam" / "gt_mesh_cull_virt_cams.ply").is_file()
    text = " ".join(result.output.split())
    assert "every 2nd pose of the whole ground-truth trajectory's 40" in text
    assert "Acc. floor [cm]" in text and data["accuracy_floor_m"] > 0
