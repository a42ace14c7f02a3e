"""Trajectory files: TUM (`timestamp tx ty tz qx qy qz qw`, what evo reads) and KITTI
(12 numbers a line: the top 3x4 of each pose).

Convention: poses are c2w 4x4 in metres; quaternions xyzw.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from slamcore.errors import FormatError
from slamcore.formats.text import read_text
from slamcore.geometry.quaternion import pose_from_tq, pose_to_tq, rigid_mask
from slamcore.utils.atomic import atomic_write_text


@dataclass(frozen=True)
class Trajectory:
    """Timestamped poses. Shape: timestamps (N,), poses (N, 4, 4)."""

    timestamps: NDArray[np.float64]
    poses: NDArray[np.float64]

    def __post_init__(self) -> None:
        if self.poses.ndim != 3 or self.poses.shape[1:] != (4, 4):
            raise FormatError(f"poses must be (N, 4, 4), got {self.poses.shape}")
        if len(self.timestamps) != len(self.poses):
            raise FormatError(
                f"{len(self.timestamps)} timestamps for {len(self.poses)} poses"
            )

    def __len__(self) -> int:
        return len(self.timestamps)

    @property
    def positions(self) -> NDArray[np.float64]:
        return self.poses[:, :3, 3]


def _check_rigid(poses: NDArray[np.float64], path: Path, lines: list[int]) -> None:
    bad = np.flatnonzero(~rigid_mask(poses, tol=1e-3))  # one pass: checkpoints call this
    if len(bad):
        raise FormatError(f"{path}:{lines[bad[0]]}: pose is not a finite rigid transform")


def _numeric_rows(path: Path, width: int) -> tuple[NDArray[np.float64], list[int]]:
    text = read_text(path, "trajectory file")
    rows, lines = [], []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.replace(",", " ").strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        if len(parts) != width:
            raise FormatError(f"{path}:{number}: expected {width} numbers, got {len(parts)}")
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise FormatError(f"{path}:{number}: not a number in '{line}'") from None
        if not np.all(np.isfinite(values)):
            raise FormatError(f"{path}:{number}: NaN or infinite value")
        rows.append(values)
        lines.append(number)
    if not rows:
        raise FormatError(f"trajectory file {path} holds no poses")
    return np.asarray(rows, dtype=np.float64), lines


def read_tum(path: Path) -> Trajectory:
    """Read a TUM trajectory; raises `FormatError` naming the file and line."""
    rows, lines = _numeric_rows(path, 8)
    norms = np.linalg.norm(rows[:, 4:8], axis=1)
    bad = np.nonzero(np.abs(norms - 1.0) > 1e-2)[0]
    if len(bad):
        raise FormatError(f"{path}:{lines[bad[0]]}: quaternion is not unit length")
    poses = pose_from_tq(rows[:, 1:4], rows[:, 4:8])
    return Trajectory(timestamps=rows[:, 0], poses=poses)


def format_tum(traj: Trajectory) -> str:
    t, q = pose_to_tq(traj.poses)
    out = []
    for ts, ti, qi in zip(traj.timestamps, t, q):
        values = " ".join(f"{v:.9f}" for v in (*ti, *qi))
        out.append(f"{ts:.6f} {values}")
    return "\n".join(out) + "\n"


def tum_text(path: Path, traj: Trajectory) -> str:
    """The text `write_tum` writes to `path` (checked: every rotation is a rotation)."""
    _check_rigid(traj.poses, Path(path), list(range(1, len(traj) + 1)))
    return format_tum(traj)


def write_tum(path: Path, traj: Trajectory) -> Path:
    """Write a TUM trajectory atomically."""
    return atomic_write_text(Path(path), tum_text(path, traj))


def read_kitti(path: Path) -> NDArray[np.float64]:
    """Read KITTI poses. Shape: (N, 4, 4)."""
    rows, lines = _numeric_rows(path, 12)
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :4] = rows.reshape(-1, 3, 4)
    _check_rigid(poses, Path(path), lines)
    return poses


def write_kitti(path: Path, poses: NDArray[np.float64]) -> Path:
    text = "\n".join(" ".join(f"{v:.9e}" for v in p[:3, :4].ravel()) for p in poses) + "\n"
    return atomic_write_text(Path(path), text)


def read_matrix_rows(path: Path) -> NDArray[np.float64]:
    """Read one 4x4 pose per line as 16 numbers (NICE-SLAM `traj.txt`). Shape: (N, 4, 4).

    Non-finite poses are kept (as in ScanNet's invalid frames) for the caller to mark."""
    text = read_text(path, "trajectory file")
    rows = []
    for number, raw in enumerate(text.splitlines(), start=1):
        parts = raw.split()
        if not parts:
            continue
        if len(parts) != 16:
            raise FormatError(f"{path}:{number}: expected 16 numbers, got {len(parts)}")
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            raise FormatError(f"{path}:{number}: not a number") from None
    if not rows:
        raise FormatError(f"trajectory file {path} holds no poses")
    return np.asarray(rows, dtype=np.float64).reshape(-1, 4, 4)
