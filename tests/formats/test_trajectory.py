"""TUM and KITTI trajectory round trips and bad input (NaN, non-rigid, malformed lines)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slamcore.errors import FormatError
from slamcore.formats.trajectory import (
    Trajectory,
    read_kitti,
    read_matrix_rows,
    read_tum,
    write_kitti,
    write_tum,
)
from slamcore.geometry.quaternion import pose_from_tq


def _poses(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    t = rng.uniform(-3, 3, (n, 3))
    return pose_from_tq(t, q / np.linalg.norm(q, axis=1, keepdims=True))


def test_tum_round_trip(tmp_path: Path) -> None:
    traj = Trajectory(timestamps=1305031102.175304 + np.arange(6) * 0.033, poses=_poses(6))
    write_tum(tmp_path / "t.tum", traj)
    back = read_tum(tmp_path / "t.tum")
    np.testing.assert_allclose(back.timestamps, traj.timestamps, atol=1e-6)
    np.testing.assert_allclose(back.poses, traj.poses, atol=1e-8)


def test_tum_reader_matches_evo(tmp_path: Path) -> None:
    pytest.importorskip("evo")
    from evo.tools import file_interface

    traj = Trajectory(timestamps=np.arange(4, dtype=np.float64) * 0.1, poses=_poses(4, seed=3))
    write_tum(tmp_path / "t.tum", traj)
    evo_traj = file_interface.read_tum_trajectory_file(str(tmp_path / "t.tum"))
    np.testing.assert_allclose(np.stack(evo_traj.poses_se3), traj.poses, atol=1e-8)


def test_kitti_round_trip(tmp_path: Path) -> None:
    poses = _poses(5, seed=1)
    write_kitti(tmp_path / "k.txt", poses)
    np.testing.assert_allclose(read_kitti(tmp_path / "k.txt"), poses, atol=1e-8)


def test_matrix_rows_reads_16_numbers_a_line(tmp_path: Path) -> None:
    poses = _poses(3, seed=2)
    (tmp_path / "traj.txt").write_text("\n".join(" ".join(repr(float(x)) for x in p.ravel()) for p in poses))
    np.testing.assert_array_equal(read_matrix_rows(tmp_path / "traj.txt"), poses)


def test_tum_nan_is_rejected_with_file_and_line(tmp_path: Path) -> None:
    (tmp_path / "t.tum").write_text("# header\n0 0 0 0 0 0 0 1\n1 nan 0 0 0 0 0 1\n")
    with pytest.raises(FormatError, match=r"t.tum:3: NaN"):
        read_tum(tmp_path / "t.tum")


def test_tum_bad_quaternion_and_width(tmp_path: Path) -> None:
    (tmp_path / "q.tum").write_text("0 0 0 0 0 0 0 2\n")
    with pytest.raises(FormatError, match=r"q.tum:1: quaternion"):
        read_tum(tmp_path / "q.tum")
    (tmp_path / "w.tum").write_text("0 0 0 0 0 0 1\n")
    with pytest.raises(FormatError, match=r"w.tum:1: expected 8 numbers"):
        read_tum(tmp_path / "w.tum")
    with pytest.raises(FormatError, match="missing.tum does not exist"):
        read_tum(tmp_path / "missing.tum")


def test_kitti_non_rigid_is_rejected_with_file_and_line(tmp_path: Path) -> None:
    good = " ".join(map(str, np.eye(4)[:3].ravel()))
    scaled = " ".join(map(str, (2 * np.eye(4))[:3].ravel()))
    (tmp_path / "k.txt").write_text(f"{good}\n{scaled}\n")
    with pytest.raises(FormatError, match=r"k.txt:2: pose is not a finite rigid"):
        read_kitti(tmp_path / "k.txt")


def test_write_tum_refuses_non_rigid(tmp_path: Path) -> None:
    poses = _poses(2)
    poses[1, :3, :3] *= 1.5
    with pytest.raises(FormatError, match="not a finite rigid"):
        write_tum(tmp_path / "t.tum", Trajectory(np.arange(2.0), poses))
    assert not (tmp_path / "t.tum").exists()
