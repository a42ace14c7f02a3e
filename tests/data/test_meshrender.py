"""Mesh-rendered sequences: depth of a box room against the analytic plane distances, colour
against barycentric interpolation, the trajectory formats, and the workflow's options."""

from __future__ import annotations

import dataclasses
import logging
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from slamcore.data.meshrender import (
    REPLICA_CAMERA,
    MeshSequence,
    has_times,
    read_trajectory,
    vertex_colors_or_grey,
)
from slamcore.data.parsers import PARSERS, ParserOptions
from slamcore.data.sequence import Sequence
from slamcore.errors import DataError, FormatError
from slamcore.formats.ply import read_ply, write_ply
from slamcore.formats.trajectory import Trajectory, write_tum
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.workflows.prepare.prepare import PrepareOptions, prepare
from tests.conftest import shared_data
from tests.present import present

INTR = Intrinsics(width=40, height=30, fx=20.0, fy=20.0, cx=19.5, cy=14.5)
HALF = np.array([2.0, 1.5, 3.0])  # box room half-extents, metres


def box_room(colors: bool = True) -> TriangleMesh:
    """A closed box [-HALF, HALF] as 12 triangles, vertex colours from the corner signs."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], np.int64)
    rgb = ((corners + 1) * 127.5).astype(np.uint8) if colors else None
    return TriangleMesh(corners * HALF, faces, rgb)


def poses(n: int, seed: int = 0) -> np.ndarray:
    """`n` c2w poses inside the room, random orientations. Shape: (n, 4, 4)."""
    rng = np.random.default_rng(seed)
    out = np.tile(np.eye(4), (n, 1, 1))
    out[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    out[:, :3, 3] = rng.uniform(-0.5, 0.5, (n, 3)) * HALF
    return out


def analytic_box_depth(c2w: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """Depth along the optical axis to the nearest wall of the room. Shape: (H, W)."""
    v, u = np.mgrid[0:intr.height, 0:intr.width]
    cam = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones(u.shape)], -1)
    d = cam @ c2w[:3, :3].T  # world directions with camera z = 1
    o = c2w[:3, 3]
    with np.errstate(divide="ignore"):
        t = np.where(d > 0, (HALF - o) / d, (-HALF - o) / d)  # the wall ahead on each axis
    return t.min(-1)


def test_box_room_depth_is_the_plane_distance() -> None:
    traj = Trajectory(np.arange(5.0), poses(5))
    seq = MeshSequence(box_room(), traj, INTR, max_depth=100.0)
    for i in range(5):
        frame = seq.frame(i)
        want = analytic_box_depth(traj.poses[i], INTR)
        assert frame.depth.min() > 0  # a closed room: every ray hits a wall
        np.testing.assert_allclose(frame.depth, want, rtol=1e-5, atol=1e-5)
        np.testing.assert_array_equal(frame.gt_pose, traj.poses[i])


def test_max_depth_marks_far_walls_invalid() -> None:
    traj = Trajectory(np.zeros(1), poses(1, seed=3))
    depth = MeshSequence(box_room(), traj, INTR, max_depth=2.5).frame(0).depth
    want = analytic_box_depth(traj.poses[0], INTR)
    np.testing.assert_array_equal(depth == 0, want > 2.5)


def test_colour_is_the_barycentric_blend_not_the_nearest_vertex() -> None:
    # one triangle in the plane z = 2, red/green/blue corners, camera at the origin looking +z
    tri = np.array([[-1.5, -1.0, 2.0], [1.5, -1.0, 2.0], [0.0, 1.2, 2.0]])
    rgb = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255]], np.uint8)
    mesh = TriangleMesh(tri, np.array([[0, 1, 2]]), rgb)
    frame = MeshSequence(mesh, Trajectory(np.zeros(1), np.eye(4)[None]), INTR, 10.0).frame(0)
    v, u = np.mgrid[0:INTR.height, 0:INTR.width]
    # the hit point in the plane z = 2 and its barycentric weights, solved in float64
    p = np.stack([(u - INTR.cx) / INTR.fx * 2.0, (v - INTR.cy) / INTR.fy * 2.0], -1)
    m = np.stack([tri[1, :2] - tri[0, :2], tri[2, :2] - tri[0, :2]], 1)
    wu, wv = np.moveaxis(np.linalg.solve(m, (p - tri[0, :2])[..., None])[..., 0], -1, 0)
    weights = np.stack([1 - wu - wv, wu, wv], -1)
    inside = (weights > 1e-3).all(-1)
    assert inside.sum() > 100
    np.testing.assert_allclose(frame.rgb[inside], weights[inside], atol=2e-3)
    assert frame.depth[inside] == pytest.approx(2.0, abs=1e-5)
    outside = (weights < -1e-3).any(-1)
    assert (frame.depth[outside] == 0).all() and (frame.rgb[outside] == 0).all()


def test_mesh_without_colours_renders_grey_and_warns(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING):
        mesh = vertex_colors_or_grey(box_room(colors=False), Path("room.ply"))
    assert "room.ply has no vertex colours" in caplog.text
    frame = MeshSequence(mesh, Trajectory(np.zeros(1), poses(1)), INTR, 100.0).frame(0)
    np.testing.assert_allclose(frame.rgb, 128 / 255, atol=1e-6)


def _formats(folder: Path, traj: Trajectory) -> dict[str, Path]:
    """The same poses in every supported trajectory format."""
    folder.mkdir()
    replica = folder / "traj.txt"
    np.savetxt(replica, traj.poses.reshape(len(traj), 16))
    tum = write_tum(folder / "traj.tum", traj)
    stacked = folder / "poses.txt"
    np.savetxt(stacked, traj.poses.reshape(-1, 4))
    scenes = folder / "seq-01"
    scenes.mkdir()
    for i, pose in enumerate(traj.poses):
        np.savetxt(scenes / f"frame-{i:06d}.pose.txt", pose)
    return {"replica": replica, "tum": tum, "stacked": stacked, "sevenscenes": scenes}


def test_every_trajectory_format_gives_the_same_poses(tmp_path: Path) -> None:
    # TUM keeps its own times; the 4x4 formats have none: frame k at k / fps (30 Hz default)
    traj = Trajectory(np.arange(4.0), poses(4))
    for name, path in _formats(tmp_path / "t", traj).items():
        got, at_10 = read_trajectory(path), read_trajectory(path, fps=10.0)
        np.testing.assert_allclose(got.poses, traj.poses, atol=1e-8, err_msg=name)
        timed = name == "tum"
        assert has_times(path) == timed
        np.testing.assert_allclose(got.timestamps, traj.timestamps / (1 if timed else 30),
                                   err_msg=name)
        np.testing.assert_allclose(at_10.timestamps, traj.timestamps / (1 if timed else 10),
                                   err_msg=name)


def test_non_rigid_pose_names_the_line(tmp_path: Path) -> None:
    bad = poses(3)
    bad[2, :3, :3] *= 1.1
    np.savetxt(tmp_path / "traj.txt", bad.reshape(3, 16))
    with pytest.raises(FormatError, match=r"traj\.txt:3: pose is not a rigid"):
        read_trajectory(tmp_path / "traj.txt")
    (tmp_path / "odd.txt").write_text("1 2 3\n")
    with pytest.raises(FormatError, match="expected lines of 16 numbers"):
        read_trajectory(tmp_path / "odd.txt")


@pytest.fixture(scope="module")
def room(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Trajectory]:
    folder = tmp_path_factory.mktemp("room")
    traj = Trajectory(np.arange(10.0), poses(10, seed=1))
    mesh = write_ply(folder / "room.ply", box_room())
    traj_path = folder / "traj.txt"
    np.savetxt(traj_path, traj.poses.reshape(-1, 16))
    return mesh, traj_path, traj


def test_prepare_frames_and_resize(room: tuple[Path, Path, Trajectory], tmp_path: Path) -> None:
    mesh, traj_path, traj = room
    opts = PrepareOptions(trajectory=traj_path, frames="2:9:3", resize="60x34")
    result = prepare(mesh, tmp_path / "seq", options=opts)
    assert result.kind == "render"
    seq = Sequence(result.sequence_dir)
    assert len(seq) == 3 and seq.meta.source_format == "render"
    assert seq.intrinsics == Intrinsics(60, 34, 30.0, 30.0, 29.5, 16.5)  # Replica's, halved
    assert seq.meta.preprocessing.resize == (60, 34)
    np.testing.assert_allclose(seq.timestamps, np.array([2, 5, 8]) / 30, atol=1e-6)  # 30 Hz
    assert result.assumed_fps == 30.0
    np.testing.assert_allclose(present(seq.gt_poses), traj.poses[[2, 5, 8]], atol=1e-6)
    for k, i in enumerate((2, 5, 8)):  # rendered at the output size, not resized after
        want = analytic_box_depth(traj.poses[i], seq.intrinsics)
        np.testing.assert_allclose(seq.frame(k).depth, want, atol=1.0 / 6553.5)
    assert seq.gt_mesh_path is not None


def test_prepare_skips_frames_that_see_nothing(room: tuple[Path, Path, Trajectory],
                                               tmp_path: Path) -> None:
    mesh, _, traj = room
    outside = traj.poses.copy()
    outside[[1, 4], :3, 3] = [0.0, 0.0, -50.0]  # far behind the room
    outside[[1, 4], :3, :3] = np.diag([1.0, -1.0, -1.0])  # looking along -z, away from it
    path = tmp_path / "traj.txt"
    np.savetxt(path, outside.reshape(-1, 16))
    result = prepare(mesh, tmp_path / "seq", options=PrepareOptions(trajectory=path,
                                                                     size="40x30"))
    assert result.skipped == (1, 4)
    seq = Sequence(result.sequence_dir)
    assert len(seq) == 8
    np.testing.assert_allclose(seq.timestamps, np.array([0, 2, 3, 5, 6, 7, 8, 9]) / 30,
                               atol=1e-6)
    with pytest.raises(DataError, match="no frame of the selection sees the mesh"):
        prepare(mesh, tmp_path / "none", options=PrepareOptions(trajectory=path, frames="1:2",
                                                                size="40x30"))
    assert not (tmp_path / "none").exists()


@pytest.mark.slow
def test_rendered_office0_depth_matches_the_real_frame() -> None:
    """Within 1 mm median with the principal point at (599, 339), where the real frames'
    rays go (benchmarks/replica_check.py); Replica's published (599.5, 339.5) reads ~1.4 mm."""
    root = shared_data("replica_office0_4frames")
    real = PARSERS["replica"][1](root / "office0", ParserOptions()).load(0)
    traj = read_trajectory(root / "office0" / "traj.txt")
    assert len(traj) == 2000
    seq = MeshSequence(read_ply(root / "office0_mesh.ply"), traj, REPLICA_CAMERA, 10.0)
    for cx, cy, limit in ((599.0, 339.0, 1e-3), (599.5, 339.5, 2e-3)):
        intr = dataclasses.replace(REPLICA_CAMERA, cx=cx, cy=cy)
        _, depth = seq.render(traj.poses[0], intr)
        both = (depth > 0) & (real.depth > 0)
        assert both.mean() > 0.95
        assert np.median(np.abs(depth[both] - real.depth[both])) < limit, (cx, cy)


def _peak_mib(run: Callable[[], object]) -> float:
    tracemalloc.start()
    try:
        run()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


@pytest.mark.slow
def test_prepare_streams_frames_to_disk(room: tuple[Path, Path, Trajectory],
                                        tmp_path: Path) -> None:
    """Peak memory does not grow with the frame count: 200 frames peak within 2 MiB of 20
    frames, where holding them would take 22 MiB more (float32 rgb + depth, 120x68)."""
    mesh, _, _ = room
    path = tmp_path / "long.txt"
    np.savetxt(path, poses(200, seed=5).reshape(-1, 16))
    runs = {
        "render": lambda n, out: prepare(mesh, out, options=PrepareOptions(
            trajectory=path, size="120x68", frames=f"0:{n}")),
        "synthetic": lambda n, out: prepare("synthetic", out, options=PrepareOptions(
            frames=str(n), resize="120x68", scene="warehouse")),
    }
    for name, run in runs.items():
        run(2, tmp_path / f"{name}-warm")  # imports and caches out of the measurement
        small = _peak_mib(lambda: run(20, tmp_path / f"{name}-20"))  # noqa: B023
        large = _peak_mib(lambda: run(200, tmp_path / f"{name}-200"))  # noqa: B023
        assert len(Sequence(tmp_path / f"{name}-200")) == 200
        assert large < small + 2.0, (name, small, large)
