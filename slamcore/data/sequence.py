"""The canonical prepared sequence (DESIGN.md section 3): writer and validating reader.

Layout: `sequence.json`, `rgb/000000.png`, `depth/000000.png` (16-bit), `timestamps.txt`,
and when known `groundtruth.tum` (valid poses only) and `gt_mesh.ply`.

Convention: poses are c2w 4x4 (OpenCV camera axes) in metres; depth float32 metres, 0 =
invalid; frames without a valid ground-truth pose have NaN rows in `gt_poses`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from slamcore.data.frame import Frame
from slamcore.data.meta import SequenceMeta, bounds_tuple, read_meta, write_meta
from slamcore.errors import DataError, FormatError
from slamcore.formats.images import read_depth, read_rgb, write_depth, write_rgb
from slamcore.formats.ply import write_ply
from slamcore.formats.trajectory import Trajectory, read_tum, write_tum
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.geometry.quaternion import is_rigid
from slamcore.utils.atomic import atomic_directory, atomic_write_text
from slamcore.utils.stamps import nearest

log = logging.getLogger(__name__)

#: Called with (frames done, frames in total; 0 when unknown).
ProgressFn = Callable[[int, int], None]

META_FILE = "sequence.json"
TIMESTAMPS_FILE = "timestamps.txt"
GT_FILE = "groundtruth.tum"
MESH_FILE = "gt_mesh.ply"
#: In a frame subset of another sequence: the ground truth of every frame of that source (the
#: trajectory Co-SLAM's fixed culling uses, so a subset is scored as its source would be).
WHOLE_GT_FILE = "groundtruth_whole.tum"


def frame_file(i: int) -> str:
    """File name of frame `i` inside `rgb/` and `depth/`."""
    return f"{i:06d}.png"


def _check_frame(frame: Frame, i: int, intr: Intrinsics) -> None:
    want = (intr.height, intr.width)
    if frame.rgb.shape != (*want, 3) or frame.depth.shape != want:
        raise DataError(
            f"frame {i}: colour {frame.rgb.shape[:2]} / depth {frame.depth.shape} do not match "
            f"the sequence size {intr.width}x{intr.height}"
        )
    if frame.gt_pose is not None and not is_rigid(frame.gt_pose, tol=1e-3):
        raise DataError(f"frame {i}: ground-truth pose is not a finite rigid transform")


def _write_frames(folder: Path, meta: SequenceMeta, frames: Iterable[Frame],
                  progress: ProgressFn | None) -> tuple[list[float], list[NDArray | None]]:
    (folder / "rgb").mkdir()
    (folder / "depth").mkdir()
    stamps: list[float] = []
    poses: list[NDArray | None] = []
    for i, frame in enumerate(frames):
        _check_frame(frame, i, meta.intrinsics)
        if stamps and not frame.timestamp > stamps[-1]:
            raise DataError(f"frame {i}: timestamp {frame.timestamp:.6f} does not increase")
        write_rgb(folder / "rgb" / frame_file(i), frame.rgb)
        write_depth(folder / "depth" / frame_file(i), frame.depth, meta.depth_scale)
        stamps.append(float(frame.timestamp))
        poses.append(frame.gt_pose)
        if progress is not None:
            progress(i + 1, meta.n_frames)
    if not stamps:
        raise DataError("no frames to write: the frame selection is empty")
    if meta.n_frames and len(stamps) != meta.n_frames:
        raise DataError(f"expected {meta.n_frames} frames, the source gave {len(stamps)}")
    return stamps, poses


def format_timestamps(stamps: Iterable[float]) -> str:
    return "# timestamp [s] of frame i (rgb/i.png, depth/i.png), one a line\n" + "".join(
        f"{t:.6f}\n" for t in stamps)


def write_sequence(out_dir: Path, meta: SequenceMeta, frames: Iterable[Frame],
                   gt_mesh: TriangleMesh | None = None,
                   progress: ProgressFn | None = None) -> Path:
    """Write a canonical sequence folder atomically (all of it, or nothing on error).

    `meta.n_frames` is the expected count (0: take what `frames` yields); `has_gt`,
    `n_gt_valid` and `has_gt_mesh` are filled in from the data. Returns `out_dir`.
    """
    out_dir = Path(out_dir)
    with atomic_directory(out_dir) as tmp:
        stamps, poses = _write_frames(tmp, meta, frames, progress)
        valid = [i for i, p in enumerate(poses) if p is not None]
        final = dataclasses.replace(
            meta, n_frames=len(stamps), has_gt=bool(valid), n_gt_valid=len(valid),
            has_gt_mesh=gt_mesh is not None, bounds=bounds_tuple(meta.bounds))
        atomic_write_text(tmp / TIMESTAMPS_FILE, format_timestamps(stamps))
        if valid:
            traj = Trajectory(np.asarray([stamps[i] for i in valid]),
                              np.stack([poses[i] for i in valid]).astype(np.float64))  # type: ignore[misc]
            write_tum(tmp / GT_FILE, traj)
        if gt_mesh is not None:
            write_ply(tmp / MESH_FILE, gt_mesh)
        write_meta(tmp / META_FILE, final)
    log.debug("wrote %d frames to %s", len(stamps), out_dir)
    return out_dir


def read_timestamps(path: Path) -> NDArray[np.float64]:
    """Read `timestamps.txt`. Shape: (N,)."""
    try:
        lines = Path(path).read_text().splitlines()
    except FileNotFoundError:
        raise DataError(f"{path} is missing") from None
    values = []
    for number, line in enumerate(lines, start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        try:
            values.append(float(line.split()[0]))
        except ValueError:
            raise FormatError(f"{path}:{number}: not a timestamp: '{line}'") from None
    return np.asarray(values, dtype=np.float64)


def match_timestamps(frame_stamps: NDArray, traj: Trajectory, path: Path,
                     tol: float = 1e-4) -> NDArray[np.float64]:
    """Poses of `traj` at exactly (within `tol` s) the frame timestamps; NaN where absent.

    Each pose goes to its nearest frame (utils.stamps' rule); two poses at one frame leave
    the later pose of the file there. Shape: frame_stamps (N,) -> (N, 4, 4). A pose that
    matches no frame is a `DataError`."""
    index, diff = nearest(traj.timestamps, frame_stamps)
    far = np.nonzero(diff > tol)[0]
    if len(far):
        k = int(far[0])
        raise DataError(f"{path}: pose {k + 1} at t={traj.timestamps[k]:.6f} matches no "
                        "frame of the sequence")
    out = np.full((len(frame_stamps), 4, 4), np.nan)
    for k, i in enumerate(index):
        out[i] = traj.poses[k]
    return out


def _check_image_files(folder: Path, n: int) -> None:
    """Every frame has its rgb and depth PNG, and nothing else is there."""
    for sub in ("rgb", "depth"):
        directory = folder / sub
        if not directory.is_dir():
            raise DataError(f"{directory} is missing: not a complete prepared sequence")
        names = {p.name for p in directory.iterdir() if p.suffix == ".png"}
        for i in range(n):
            if frame_file(i) not in names:
                raise DataError(f"{directory / frame_file(i)} is missing "
                                f"({folder / META_FILE} lists {n} frames)")
        if len(names) != n:
            raise DataError(f"{directory} holds {len(names)} images but {folder / META_FILE} "
                            f"lists {n} frames")


def resize_rgbd(rgb: NDArray, depth: NDArray, width: int, height: int
                ) -> tuple[NDArray, NDArray]:
    """Resize colour (area/linear) and depth (nearest: no mixing across edges).

    Shape: rgb (H, W, 3), depth (H, W) -> (height, width, 3), (height, width)."""
    if rgb.shape[:2] == (height, width):
        return rgb, depth
    shrink = width < rgb.shape[1]
    rgb = cv2.resize(rgb, (width, height),
                     interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
    depth = cv2.resize(depth, (width, height), interpolation=cv2.INTER_NEAREST)
    return rgb, depth


class Sequence:
    """A validated prepared sequence, read lazily frame by frame.

    `size` = (width, height) reads every frame at that working resolution, with intrinsics
    scaled (`Intrinsics.resized`); the files are untouched.
    """

    def __init__(self, path: Path, size: tuple[int, int] | None = None) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise DataError(f"sequence folder {self.path} does not exist")
        if not (self.path / META_FILE).is_file():
            raise DataError(f"{self.path} is not a prepared sequence (no {META_FILE}); "
                            "make one with `slam prepare`")
        self.meta: SequenceMeta = read_meta(self.path / META_FILE)
        self._stamps = read_timestamps(self.path / TIMESTAMPS_FILE)
        if len(self._stamps) != self.meta.n_frames:
            raise DataError(f"{self.path / TIMESTAMPS_FILE} lists {len(self._stamps)} frames but "
                            f"{self.path / META_FILE} says {self.meta.n_frames}")
        _check_image_files(self.path, self.meta.n_frames)
        self._gt = self._read_gt()
        self.native_intrinsics: Intrinsics = self.meta.intrinsics
        self.intrinsics: Intrinsics = (self.meta.intrinsics if size is None
                                       else self.meta.intrinsics.resized(*size))

    def _read_gt(self) -> NDArray[np.float64] | None:
        path = self.path / GT_FILE
        if not self.meta.has_gt:
            return None
        if not path.is_file():
            raise DataError(f"{path} is missing but {self.path / META_FILE} says has_gt")
        return match_timestamps(self._stamps, read_tum(path), path)

    def resized(self, width: int, height: int) -> Sequence:
        """The same sequence read at `width` x `height`."""
        return Sequence(self.path, size=(width, height))

    def __len__(self) -> int:
        return self.meta.n_frames

    def __iter__(self) -> Iterator[Frame]:
        return (self.frame(i) for i in range(len(self)))

    @property
    def name(self) -> str:
        return self.meta.name

    @property
    def bounds(self) -> NDArray[np.float64]:
        """Scene box. Shape: (2, 3) min and max corner, world metres."""
        return np.asarray(self.meta.bounds, dtype=np.float64)

    @property
    def timestamps(self) -> NDArray[np.float64]:
        """Shape: (N,) seconds."""
        return self._stamps.copy()

    @property
    def gt_poses(self) -> NDArray[np.float64] | None:
        """Ground-truth c2w poses or None. Shape: (N, 4, 4), NaN rows where `gt_valid` is False."""
        return None if self._gt is None else self._gt.copy()

    @property
    def gt_valid(self) -> NDArray[np.bool_]:
        """Shape: (N,) True where a ground-truth pose is known."""
        if self._gt is None:
            return np.zeros(len(self), dtype=bool)
        return np.isfinite(self._gt).all(axis=(1, 2))  # type: ignore[return-value]

    def gt_trajectory(self) -> Trajectory | None:
        """The ground truth of the frames whose pose is known, as a trajectory (None without
        ground truth)."""
        if self._gt is None:
            return None
        valid = self.gt_valid
        return Trajectory(self._stamps[valid], self._gt[valid])

    @property
    def gt_mesh_path(self) -> Path | None:
        path = self.path / MESH_FILE
        return path if self.meta.has_gt_mesh and path.is_file() else None

    def fingerprint(self) -> str:
        """Short sha256 of sequence.json and timestamps.txt (identifies the content)."""
        digest = hashlib.sha256((self.path / META_FILE).read_bytes())
        digest.update((self.path / TIMESTAMPS_FILE).read_bytes())
        return digest.hexdigest()[:16]

    def frame(self, i: int) -> Frame:
        """Frame `i` (colour [0, 1], depth metres) at the working resolution."""
        if not 0 <= i < len(self):
            raise DataError(f"frame {i} is out of range: {self.path} has {len(self)} frames")
        rgb_path, depth_path = self.path / "rgb" / frame_file(i), self.path / "depth" / frame_file(i)
        rgb, depth = read_rgb(rgb_path), read_depth(depth_path, self.meta.depth_scale)
        native = (self.native_intrinsics.height, self.native_intrinsics.width)
        for path, shape in ((rgb_path, rgb.shape[:2]), (depth_path, depth.shape)):
            if shape != native:
                raise DataError(f"{path} is {shape[1]}x{shape[0]} but {self.path / META_FILE} "
                                f"says {native[1]}x{native[0]}")
        pose = None
        if self._gt is not None and np.isfinite(self._gt[i]).all():
            pose = self._gt[i].copy()
        return frame_from_images(i, float(self._stamps[i]), rgb, depth, self.intrinsics, pose)


def frame_from_images(index: int, timestamp: float, rgb: NDArray[np.uint8],
                      depth: NDArray[np.float32], size: Intrinsics,
                      pose: NDArray[np.float64] | None = None) -> Frame:
    """A frame from 8-bit colour and metric depth, resized to `size`'s resolution as a
    prepared sequence's frames are read (so a camera's frame and the same frame read back
    from disk are the same arrays). Shape: rgb (H, W, 3) uint8, depth (H, W) metres."""
    rgb, depth = resize_rgbd(rgb, depth, size.width, size.height)
    return Frame(index=index, timestamp=timestamp,
                 rgb=(rgb.astype(np.float32) / np.float32(255.0)), depth=depth, gt_pose=pose)
