"""Sequences rendered from a mesh with vertex colours along a camera trajectory
(`slam prepare MESH.ply --trajectory FILE`, source kind `render`).

Trajectory formats, told apart by their content: a Replica/NICE-SLAM `traj.txt` (16 numbers
a line, the flattened c2w), a TUM file (`timestamp tx ty tz qx qy qz qw`), 7-Scenes 4x4 pose
text (one `frame-*.pose.txt`, a file of stacked 4x4 matrices, or a folder of pose files).

Convention: poses c2w 4x4, metres, OpenCV camera axes (as all three datasets store them);
timestamps are TUM's own, else the frame numbers (as the Replica parser does); depth is
along the optical axis, 0 where the ray hits nothing or lies beyond `max_depth`.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from slamcore.data.frame import Frame
from slamcore.data.parsers.common import (
    DEFAULT_FPS,
    checked_pose,
    frame_times,
    numbered_files,
    read_matrix_text,
)
from slamcore.data.raycast import (
    MeshCaster,
    camera_rays,
    face_colors,
    hit_depth,
    interpolate_vertex_colors,
)
from slamcore.errors import DataError, FormatError
from slamcore.formats.text import read_text
from slamcore.formats.trajectory import Trajectory, read_matrix_rows, read_tum
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh

log = logging.getLogger(__name__)

#: Replica's camera (NICE-SLAM's cam_params) and its depth PNG units per metre.
REPLICA_CAMERA = Intrinsics(width=1200, height=680, fx=600.0, fy=600.0, cx=599.5, cy=339.5)
REPLICA_DEPTH_SCALE = 6553.5
#: Colour of a mesh without vertex colours (mid grey).
GREY = 128
MESH_SUFFIXES = (".ply",)
_POSE_FILE = r"frame-(\d+)\.pose\.txt"


def _matrix_rows(path: Path, fps: float | None) -> Trajectory:
    poses = read_matrix_rows(path)
    return Trajectory(np.asarray(frame_times(len(poses), fps)),
                      _rigid(poses, [f"{path}:{i + 1}" for i in range(len(poses))]))


def _rigid(poses: NDArray[np.float64], where: list[str]) -> NDArray[np.float64]:
    for pose, place in zip(poses, where):
        if checked_pose(pose, place) is None:
            raise FormatError(f"{place}: NaN or infinite value in the pose")
    return poses


def _stacked_4x4(path: Path, n_numbers: int, fps: float | None) -> Trajectory:
    if n_numbers % 16:
        raise FormatError(f"{path}: {n_numbers} numbers are not whole 4x4 matrices")
    poses = read_matrix_text(path, n_numbers // 16 * 4, 4).reshape(-1, 4, 4)
    where = [f"{path}: matrix {i + 1} (line {4 * i + 1})" for i in range(len(poses))]
    return Trajectory(np.asarray(frame_times(len(poses), fps)), _rigid(poses, where))


def _pose_folder(path: Path, fps: float | None) -> Trajectory:
    files = numbered_files(path, _POSE_FILE)
    if not files:
        raise DataError(f"trajectory folder {path} holds no frame-*.pose.txt files")
    numbers = sorted(files)
    poses = np.stack([read_matrix_text(files[n], 4, 4) for n in numbers])
    rate = DEFAULT_FPS if fps is None else fps
    return Trajectory(np.asarray(numbers, dtype=np.float64) / rate,
                      _rigid(poses, [str(files[n]) for n in numbers]))


def has_times(path: Path) -> bool:
    """Whether a trajectory file carries timestamps (TUM does; the 4x4 formats do not)."""
    path = Path(path)
    if path.is_dir():
        return False
    rows = [line.replace(",", " ").split() for line in
            read_text(path, "trajectory file", DataError).splitlines()]
    return {len(r) for r in rows if r and not r[0].startswith("#")} == {8}


def read_trajectory(path: Path, fps: float | None = None) -> Trajectory:
    """Poses of a trajectory in any of the module's formats, told by the numbers per line;
    the formats without timestamps get frame k at k / fps seconds (DEFAULT_FPS when None;
    a pose folder's frame numbers are its k)."""
    path = Path(path)
    if path.is_dir():
        return _pose_folder(path, fps)
    text = read_text(path, "trajectory file", DataError)
    rows = [line.replace(",", " ").split() for line in text.splitlines()]
    rows = [r for r in rows if r and not r[0].startswith("#")]
    widths = {len(r) for r in rows}
    if widths == {16}:
        return _matrix_rows(path, fps)
    if widths == {8}:
        return read_tum(path)
    if widths == {4}:
        return _stacked_4x4(path, 4 * len(rows), fps)
    raise FormatError(f"{path}: not a trajectory: expected lines of 16 numbers (Replica "
                      "traj.txt), 8 (TUM) or 4 (4x4 matrices), found lines of "
                      f"{', '.join(map(str, sorted(widths))) or 'nothing'}")


def vertex_colors_or_grey(mesh: TriangleMesh, path: Path) -> TriangleMesh:
    """`mesh`, given uniform grey vertex colours (with a warning) when it has none."""
    if mesh.colors is not None:
        return mesh
    log.warning("%s has no vertex colours: rendering it grey", path)
    grey = np.full(mesh.vertices.shape, GREY, dtype=np.uint8)
    return TriangleMesh(mesh.vertices, mesh.faces, grey)


class MeshSequence:
    """RGB-D frames of `mesh` seen from `traj`'s poses, each rendered when asked for.

    Colour is the barycentric blend of the hit face's vertex colours, unshaded.
    """

    def __init__(self, mesh: TriangleMesh, traj: Trajectory, intr: Intrinsics,
                 max_depth: float) -> None:
        if mesh.colors is None:
            raise DataError("mesh has no vertex colours (use vertex_colors_or_grey)")
        self.mesh, self.traj, self.intr, self.max_depth = mesh, traj, intr, max_depth
        self.corner_rgb = face_colors(mesh.colors, mesh.faces)
        self.caster = MeshCaster(mesh.vertices, mesh.faces)

    def __len__(self) -> int:
        return len(self.traj)

    def render(self, c2w: NDArray[np.float64], intr: Intrinsics
               ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Shape: c2w (4, 4) -> rgb (H, W, 3) float32 in [0, 1], depth (H, W) metres."""
        origin, dirs = camera_rays(c2w, intr)
        hits = self.caster.cast(origin, dirs)
        rgb = interpolate_vertex_colors(self.corner_rgb, hits)
        shape = (intr.height, intr.width)
        return rgb.reshape(*shape, 3), hit_depth(hits, self.max_depth).reshape(shape)

    def frame(self, i: int) -> Frame:
        """Frame `i` of the trajectory at the sequence's intrinsics."""
        pose = self.traj.poses[i]
        rgb, depth = self.render(pose, self.intr)
        return Frame(index=i, timestamp=float(self.traj.timestamps[i]), rgb=rgb, depth=depth,
                     gt_pose=pose)

    def sees_surface(self, i: int, stride: int = 8) -> bool:
        """Whether frame `i` holds any valid depth: every `stride`-th pixel first, the full
        image only when that sparse grid sees nothing (so the answer is exact)."""
        origin, dirs = camera_rays(self.traj.poses[i], self.intr)
        grid = dirs.reshape(self.intr.height, self.intr.width, 3)[::stride, ::stride]
        if (hit_depth(self.caster.cast(origin, grid.reshape(-1, 3)), self.max_depth) > 0).any():
            return True
        return bool((hit_depth(self.caster.cast(origin, dirs), self.max_depth) > 0).any())
