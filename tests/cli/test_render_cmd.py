"""`slam render RUN` through the real `slam` command: images, video, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slamcore.config import build_config
from slamcore.data.sequence import Sequence
from slamcore.formats.images import read_depth, read_rgb
from slamcore.formats.trajectory import Trajectory, read_tum, write_tum
from slamcore.formats.video import read_mp4
from slamcore.workflows.run.slam import SlamJob, run_job
from tests.cli.slam_subprocess import slam


@pytest.fixture(scope="module")
def tiny_run(tiny_sequence: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("render") / "run"
    run_job(SlamJob(tiny_sequence, run, build_config("tiny"), "slam"))
    return run


@pytest.mark.slow
def test_render_at_the_run_poses_writes_images_and_a_video(tiny_run: Path, tmp_path: Path,
                                                           tiny_sequence: Path) -> None:
    out = tmp_path / "views"
    result = slam("render", str(tiny_run), "-o", str(out), "--video", "--stride", "2")
    assert result.returncode == 0, result.stderr
    assert f"wrote {out / 'render.mp4'}" in result.stdout
    n = len(read_tum(tiny_run / "poses.tum"))
    for kind in ("rgb", "depth", "normal"):
        assert len(list((out / kind).glob("*.png"))) == n
    seq = Sequence(tiny_sequence)
    depth = read_depth(out / "depth" / "000003.png", seq.meta.depth_scale)
    assert depth.shape == (30, 40) and (depth > 0).mean() > 0.5
    assert 0.1 < np.median(depth[depth > 0]) < float(np.ptp(seq.bounds, axis=0).max())
    assert read_rgb(out / "rgb" / "000003.png").shape == (30, 40, 3)
    video = read_mp4(out / "render.mp4")
    assert video.shape == (n, 30, 80, 3)  # colour | depth


@pytest.mark.slow
def test_flythrough_renders_between_keyframes(tiny_run: Path, tmp_path: Path) -> None:
    with np.load(tiny_run / "keyframes.npz") as kf:
        k = len(kf["poses"])
    result = slam("render", str(tiny_run), "-o", str(tmp_path), "--flythrough", "2",
                  "--stride", "4", "--no-normals")
    assert result.returncode == 0, result.stderr
    assert len(list((tmp_path / "rgb").glob("*.png"))) == (k - 1) * 2 + 1
    assert not (tmp_path / "normal").exists()


@pytest.mark.slow
def test_poses_outside_the_bounds_render_empty_with_a_warning(tiny_run: Path,
                                                              tmp_path: Path) -> None:
    traj = read_tum(tiny_run / "poses.tum")
    poses = traj.poses[:2].copy()
    poses[1, :3, 3] += 1000.0
    path = write_tum(tmp_path / "far.tum", Trajectory(traj.timestamps[:2], poses))
    result = slam("render", str(tiny_run), "-o", str(tmp_path / "v"), "--poses", str(path),
                  "--stride", "4")
    assert result.returncode == 0, result.stderr
    assert "outside the scene bounds" in result.stderr
    assert read_rgb(tmp_path / "v" / "rgb" / "000001.png").max() == 0
    assert read_rgb(tmp_path / "v" / "rgb" / "000000.png").max() > 0


@pytest.mark.slow
def test_a_run_without_a_field_is_one_line(tiny_run: Path, tmp_path: Path) -> None:
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "manifest.json").write_text((tiny_run / "manifest.json").read_text())
    result = slam("render", str(bare))
    assert result.returncode == 1
    assert "holds no field" in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
