"""`slam prepare` round trips of the real data in ../shared/data (skipped when absent):
intrinsics, frame count, timestamps and poses match the source, and depth moved by the GT
poses lands on one surface (TUM: two frames agree; Replica: frames lie on the GT mesh)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from slamcore.data.detect import locate
from slamcore.data.parsers import PARSERS, ParserOptions
from slamcore.data.sequence import Sequence
from slamcore.formats.ply import read_ply
from slamcore.formats.trajectory import read_matrix_rows, read_tum
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.rays import backproject
from slamcore.workflows.prepare.prepare import prepare
from tests.conftest import DATA, shared_data
from tests.present import present

TUM = DATA / "tum_fr1_xyz_37"
REPLICA = DATA / "replica_office0_4frames"


def _need(path: Path) -> None:
    if not path.is_dir():
        pytest.skip(f"{path} is not present")


def _world_points(seq: Sequence, i: int, stride: int = 4) -> np.ndarray:
    f = seq.frame(i)
    d = np.zeros_like(f.depth)
    d[::stride, ::stride] = f.depth[::stride, ::stride]
    return backproject(seq.intrinsics, torch.from_numpy(d).double(),
                       torch.from_numpy(f.gt_pose)).numpy()


@pytest.fixture(scope="module")
def tum_seq(tmp_path_factory: pytest.TempPathFactory) -> Sequence:
    _need(TUM)
    return Sequence(prepare(TUM, tmp_path_factory.mktemp("tum") / "seq").sequence_dir)


@pytest.fixture(scope="module")
def replica_seq(tmp_path_factory: pytest.TempPathFactory) -> Sequence:
    _need(REPLICA)
    return Sequence(prepare(REPLICA, tmp_path_factory.mktemp("rep") / "seq").sequence_dir)


@pytest.mark.slow
def test_tum_round_trip(tum_seq: Sequence) -> None:
    assert tum_seq.intrinsics == Intrinsics(640, 480, 517.3, 516.5, 318.6, 255.3)
    assert len(tum_seq) == 37 and tum_seq.meta.depth_scale == 5000.0
    assert tum_seq.meta.preprocessing.undistorted
    stamps = [float(line.split()[0]) for line in (TUM / "rgb.txt").read_text().splitlines()
              if line and not line.startswith("#")]
    np.testing.assert_allclose(tum_seq.timestamps, stamps, atol=1e-6)
    gt = read_tum(TUM / "groundtruth.txt")
    assert tum_seq.gt_valid.all()
    for t, pose in zip(tum_seq.timestamps, present(tum_seq.gt_poses)):
        k = int(np.argmin(np.abs(gt.timestamps - t)))
        assert abs(gt.timestamps[k] - t) < 0.006
        assert np.linalg.norm(pose[:3, 3] - gt.poses[k, :3, 3]) < 0.005
        assert np.abs(pose[:3, :3] - gt.poses[k, :3, :3]).max() < 0.01


def test_tum_depth_matches_source_pixels(tum_seq: Sequence) -> None:
    """Depth is kept as recorded, except where the undistorted colour has no source pixel
    (black corners): there it is masked."""
    from slamcore.formats.images import read_depth

    first = sorted((TUM / "depth").iterdir())[0]
    source, ours = read_depth(first, 5000.0), tum_seq.frame(0)
    kept = ours.depth > 0
    np.testing.assert_array_equal(ours.depth[kept], source[kept])
    masked = (source > 0) & ~kept
    assert 0.001 < masked.mean() < 0.08
    black = ours.rgb.max(axis=-1) == 0  # the corners undistortion leaves empty
    assert black.any() and not (black & kept).any()


def test_tum_two_frames_land_on_the_same_surface(tum_seq: Sequence) -> None:
    a, b = _world_points(tum_seq, 0), _world_points(tum_seq, 30)
    gt = present(tum_seq.gt_poses)
    moved = np.linalg.norm(gt[30, :3, 3] - gt[0, :3, 3])
    assert moved > 0.1  # the test means something: the camera moved
    dist, _ = cKDTree(a).query(b)
    assert np.median(dist) < 0.02, np.median(dist)


def test_tum_bounds_hold_the_points(tum_seq: Sequence) -> None:
    pts = _world_points(tum_seq, 18)
    lo, hi = tum_seq.bounds
    assert ((pts >= lo) & (pts <= hi)).all(axis=1).mean() > 0.99


@pytest.mark.slow
def test_replica_round_trip(replica_seq: Sequence) -> None:
    assert replica_seq.intrinsics == Intrinsics(1200, 680, 600.0, 600.0, 599.5, 339.5)
    assert len(replica_seq) == 4 and replica_seq.meta.depth_scale == 6553.5
    np.testing.assert_allclose(replica_seq.timestamps, np.arange(4) / 30, atol=1e-6)  # 30 Hz
    traj = read_matrix_rows(REPLICA / "office0" / "traj.txt")
    np.testing.assert_allclose(present(replica_seq.gt_poses), traj[:4], atol=1e-7)
    assert replica_seq.gt_mesh_path is not None
    src, ours = read_ply(REPLICA / "office0_mesh.ply"), read_ply(replica_seq.gt_mesh_path)
    np.testing.assert_allclose(ours.vertices, src.vertices, atol=1e-6)
    np.testing.assert_array_equal(ours.faces, src.faces)


def test_replica_depth_lies_on_the_gt_mesh(replica_seq: Sequence) -> None:
    o3d = pytest.importorskip("open3d")
    mesh = read_ply(present(replica_seq.gt_mesh_path))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)),
                        o3d.core.Tensor(mesh.faces.astype(np.uint32)))
    for i in (0, 3):
        pts = _world_points(replica_seq, i, stride=8).astype(np.float32)
        dist = scene.compute_distance(o3d.core.Tensor(pts)).numpy()
        assert np.median(dist) < 0.02, (i, np.median(dist))


@pytest.mark.parametrize("path", [REPLICA, REPLICA / "office0", TUM,
                                  DATA / "tum_fr1_rpy_150"], ids=lambda p: p.name)
def test_real_layouts_are_detected(path: Path) -> None:
    _need(path)
    kind, root = locate(path)
    assert kind == ("replica" if "replica" in str(path) else "tum")
    raw = PARSERS[kind][1](root, ParserOptions())
    assert len(raw) in (4, 37, 150) and raw.gt_poses is not None


def test_a_source_without_timestamps_is_timed_at_the_given_rate(tmp_path: Path) -> None:
    # 7-Scenes has no timestamps: 30 Hz unless --fps says otherwise, and the result says so
    from slamcore.workflows.prepare.prepare import PrepareOptions

    src = shared_data("sevenscenes_1000")
    at_30 = prepare(src, tmp_path / "a", options=PrepareOptions(frames="0:4:1", resize="80x60"))
    at_15 = prepare(src, tmp_path / "b", options=PrepareOptions(frames="0:4:1", resize="80x60",
                                                                  fps=15.0))
    assert (at_30.assumed_fps, at_15.assumed_fps) == (30.0, 15.0)
    np.testing.assert_allclose(Sequence(tmp_path / "a").timestamps, np.arange(4) / 30, atol=1e-6)
    np.testing.assert_allclose(Sequence(tmp_path / "b").timestamps, np.arange(4) / 15, atol=1e-6)
    tum = prepare(shared_data("tum_fr1_xyz_37"), tmp_path / "c",
                  options=PrepareOptions(frames="0:3:1", resize="80x60", fps=15.0))
    assert tum.assumed_fps is None  # TUM's own timestamps are kept
