"""`slam prepare`: exit codes 0/1/2, printed paths, summary, defaults and flags."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from typer.testing import CliRunner, Result

import tests.data.raw_builders as rb
from cli.app import app
from slamcore.data.sequence import Sequence
from tests.conftest import DATA

TUM = DATA / "tum_fr1_xyz_37"
CAM = ["--fx", "20", "--fy", "20", "--cx", "7.5", "--cy", "5.5"]


def _slam(*args: str | Path) -> Result:
    return CliRunner().invoke(app, ["prepare", *map(str, args)], catch_exceptions=False)


def test_folder_kind_prints_paths_and_summary(tmp_path: Path) -> None:
    root = rb.build_folder(tmp_path / "mine")
    out = tmp_path / "seq"
    result = _slam(root, "-o", out, *CAM, "--traj", root / "traj.tum", "--depth-scale", "1000")
    assert result.exit_code == 0, result.output
    for name in ("sequence.json", "rgb", "depth", "timestamps.txt", "groundtruth.tum"):
        assert f"wrote {out / name}" in result.output
    assert "folder, 3 frames, 16x12" in result.output and "fx=20.00" in result.output
    assert "ground truth poses: yes (3/3 frames)" in result.output
    assert Sequence(out).meta.source_format == "folder"


def test_default_output_under_slam_out(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    root = rb.build_folder(tmp_path / "mine", traj=False)
    monkeypatch.chdir(tmp_path)
    result = _slam(root, *CAM, "--kind", "folder")
    assert result.exit_code == 0, result.output
    assert len(Sequence(tmp_path / "slam-out" / "mine" / "sequence")) == 3
    assert "ground truth poses: no" in result.output and "(first-frame)" in result.output


def test_synthetic(tmp_path: Path) -> None:
    out = tmp_path / "syn"
    result = _slam("synthetic", "-o", out, "--frames", "3", "--resize", "64x48", "--seed", "1")
    assert result.exit_code == 0, result.output
    assert f"wrote {out / 'gt_mesh.ply'}" in result.output
    seq = Sequence(out)
    assert len(seq) == 3 and seq.intrinsics.width == 64 and seq.gt_valid.all()
    assert seq.meta.preprocessing.bounds_source == "generator"


def test_tum_with_preprocessing_flags(tmp_path: Path) -> None:
    if not TUM.is_dir():
        pytest.skip(f"{TUM} is not present")
    out = tmp_path / "tum"
    result = _slam(TUM, "-o", out, "--frames", "0:12:4", "--resize", "320x240", "--denoise",
                   "bilateral", "--flying-pixels", "--normalize-color", "--depth-max", "4",
                   "--bounds", "-3,-3,-1,3,3,3", "--noise", "--seed", "2")
    assert result.exit_code == 0, result.output
    seq = Sequence(out)
    rec = seq.meta.preprocessing
    assert len(seq) == 3 and seq.intrinsics.width == 320 and seq.intrinsics.fx == pytest.approx(258.65)
    assert (rec.frames, rec.resize, rec.denoise, rec.noise) == ("0:12:4", (320, 240), "bilateral", True)
    assert rec.flying_pixels and rec.color_gains is not None and rec.bounds_source == "override"
    assert seq.bounds.tolist() == [[-3, -3, -1], [3, 3, 3]]
    assert seq.frame(1).depth.max() <= 4.0


def test_user_errors_exit_1_with_one_line(tmp_path: Path) -> None:
    result = _slam(tmp_path / "missing")
    assert result.exit_code == 1
    assert "error:" in result.output and "missing does not exist" in result.output
    assert "Traceback" not in result.output
    root = rb.build_folder(tmp_path / "mine")
    (tmp_path / "a_file").write_text("x")
    result = _slam(root, "-o", tmp_path / "a_file" / "seq", *CAM)
    assert result.exit_code == 1 and "a_file" in result.output
    result = _slam(root, "-o", tmp_path / "out")  # no --fx for a plain folder
    assert result.exit_code == 1 and "--fx" in result.output
    assert sorted(os.listdir(tmp_path)) == ["a_file", "mine"]


@pytest.mark.parametrize("args", [
    ["--frames", "a:b"], ["--kind", "bogus"], ["--denoise", "gauss"], ["--resize", "big"],
    ["--bounds", "1,2"], ["--crop", "x"], ["--tum-camera", "fr9"],
])
def test_usage_errors_exit_2(tmp_path: Path, args: list[str]) -> None:
    result = _slam(tmp_path, *args)
    assert result.exit_code == 2, result.output
