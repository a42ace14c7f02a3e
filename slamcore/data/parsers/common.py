"""What every raw-dataset parser returns: a `RawSequence` of lazily loadable frames.

Convention: poses are c2w 4x4 in metres with OpenCV camera axes (converted by each parser
at the dataset boundary); distortion is OpenCV's (k1, k2, p1, p2, k3); depth PNGs hold
metres * `depth_scale`.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from slamcore.data.frame import Frame
from slamcore.errors import DataError, FormatError
from slamcore.formats.images import read_depth, read_rgb
from slamcore.formats.text import read_text
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.quaternion import is_rigid

log = logging.getLogger(__name__)

#: Rotation orthonormality tolerance for poses read from datasets.
RIGID_TOL = 1e-3
#: The frame rate assumed for a source without timestamps (7-Scenes, Replica, ScanNet, a
#: plain folder, a rendered trajectory without times) when `--fps` does not give one.
DEFAULT_FPS = 30.0


def frame_times(n: int, fps: float | None) -> list[float]:
    """Timestamps of `n` frames `1 / fps` seconds apart (DEFAULT_FPS when None), from 0."""
    rate = DEFAULT_FPS if fps is None else fps
    if not rate > 0:
        raise DataError(f"--fps must be a positive frame rate, got {fps}")
    return [k / rate for k in range(n)]


@dataclass(frozen=True)
class ParserOptions:
    """Flags that complete or override what a dataset's files say (None = from the files)."""

    fx: float | None = None
    fy: float | None = None
    cx: float | None = None
    cy: float | None = None
    depth_scale: float | None = None
    trajectory: Path | None = None  # folder kind: a TUM trajectory, one pose per frame
    tum_camera: str | None = None  # fr1 | fr2 | fr3
    undistort: bool = True


@dataclass(frozen=True)
class RawFrame:
    """One source frame: file paths, timestamp and c2w ground truth (None = unknown/invalid)."""

    rgb_path: Path
    depth_path: Path
    timestamp: float
    pose: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class RawSequence:
    """A raw dataset ready to convert. Shape: distortion (5,) or None."""

    name: str
    source_format: str
    root: Path
    intrinsics: Intrinsics
    depth_scale: float
    frames: tuple[RawFrame, ...]
    distortion: NDArray[np.float64] | None = None
    gt_mesh: Path | None = None
    color_to_depth_size: bool = False
    depth_invalid_units: int | None = None
    #: False: the source has no timestamps (its frames carry their frame numbers until
    #: `timed` gives them times at a frame rate).
    has_timestamps: bool = True
    #: The rate `timed` gave the frames (None: the source's own timestamps).
    assumed_fps: float | None = None

    def timed(self, fps: float | None) -> RawSequence:
        """This sequence with times for a source without timestamps: frame k at k / fps
        seconds (`DEFAULT_FPS` when None); unchanged when the source has its own."""
        if self.has_timestamps:
            return self
        times = frame_times(len(self.frames), fps)
        frames = tuple(dataclasses.replace(f, timestamp=t) for f, t in zip(self.frames, times))
        return dataclasses.replace(self, frames=frames, has_timestamps=True,
                                   assumed_fps=DEFAULT_FPS if fps is None else fps)

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def timestamps(self) -> NDArray[np.float64]:
        """Shape: (N,) seconds."""
        return np.array([f.timestamp for f in self.frames], dtype=np.float64)

    @property
    def gt_poses(self) -> NDArray[np.float64] | None:
        """Shape: (N, 4, 4) c2w, NaN where unknown; None when no frame has one."""
        if all(f.pose is None for f in self.frames):
            return None
        nan = np.full((4, 4), np.nan)
        return np.stack([nan if f.pose is None else f.pose for f in self.frames])

    def load(self, i: int) -> Frame:
        """Frame `i` at the source resolution: colour undistorted (when a distortion is
        known; depth is then masked where the undistorted colour has no source pixel) and
        resized to the depth size where the dataset needs it."""
        raw = self.frames[i]
        depth = read_depth(raw.depth_path, self.depth_scale, self.depth_invalid_units)
        intr = self.intrinsics
        if depth.shape != (intr.height, intr.width):
            raise DataError(f"depth image {raw.depth_path} is {depth.shape[1]}x{depth.shape[0]}, "
                            f"expected {intr.width}x{intr.height}")
        rgb = read_rgb(raw.rgb_path)
        if rgb.shape[:2] != depth.shape:
            if not self.color_to_depth_size:
                raise DataError(
                    f"colour image {raw.rgb_path} is {rgb.shape[1]}x{rgb.shape[0]} but depth "
                    f"{raw.depth_path} is {depth.shape[1]}x{depth.shape[0]}")
            rgb = cv2.resize(rgb, (intr.width, intr.height), interpolation=cv2.INTER_AREA)  # type: ignore[assignment]
        if self.distortion is not None:
            rgb = cv2.undistort(rgb, intr.matrix(), self.distortion)  # type: ignore[assignment]
            depth = np.where(undistorted_coverage(intr, tuple(self.distortion)), depth, 0.0
                             ).astype(np.float32)
        return Frame(index=i, timestamp=raw.timestamp, rgb=rgb.astype(np.float32) / 255.0,
                     depth=depth, gt_pose=raw.pose)


@functools.lru_cache(maxsize=4)
def undistorted_coverage(intr: Intrinsics, distortion: tuple[float, ...]) -> NDArray[np.bool_]:
    """Pixels of the undistorted image that have a source pixel (the rest come out black,
    so their depth is masked too). Shape: (H, W) bool."""
    ones = np.full((intr.height, intr.width), 255, np.uint8)
    return cv2.undistort(ones, intr.matrix(), np.asarray(distortion)) == 255


def apply_camera_flags(intr: Intrinsics, opts: ParserOptions) -> Intrinsics:
    """`intr` with the focal lengths / principal point given as flags replaced."""
    changes = {k: float(v) for k in ("fx", "fy", "cx", "cy")
               if (v := getattr(opts, k)) is not None}
    return dataclasses.replace(intr, **changes) if changes else intr  # type: ignore[arg-type]


def read_matrix_text(path: Path, rows: int, cols: int) -> NDArray[np.float64]:
    """A `rows` x `cols` matrix of whitespace-separated numbers (inf/nan allowed; the caller
    decides). Shape: (rows, cols)."""
    text = read_text(path, "matrix file", DataError)
    try:
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise FormatError(f"{path}: not a matrix of numbers") from None
    if len(values) != rows * cols:
        raise FormatError(f"{path}: expected a {rows}x{cols} matrix, found {len(values)} numbers")
    return np.asarray(values, dtype=np.float64).reshape(rows, cols)


def checked_pose(pose: NDArray[np.float64], where: str) -> NDArray[np.float64] | None:
    """`pose` if rigid, None if it holds non-finite values (a dataset's 'invalid' marker);
    a finite non-rigid matrix is a `FormatError` naming `where`."""
    if not np.all(np.isfinite(pose)):
        return None
    if not is_rigid(pose, tol=RIGID_TOL):
        raise FormatError(f"{where}: pose is not a rigid transform (rotation not orthonormal "
                          "or bottom row not 0 0 0 1)")
    return pose


def intrinsics_from_matrix(k: NDArray[np.float64], width: int, height: int) -> Intrinsics:
    """Intrinsics from a 3x3 (or 4x4) K matrix. Shape: k (3, 3) or (4, 4)."""
    return Intrinsics(width=width, height=height, fx=float(k[0, 0]), fy=float(k[1, 1]),
                      cx=float(k[0, 2]), cy=float(k[1, 2]))


def numbered_files(folder: Path, pattern: str) -> dict[int, Path]:
    """Files in `folder` whose name fully matches regex `pattern` (one group: the frame
    number), by number."""
    rx = re.compile(pattern)
    out: dict[int, Path] = {}
    for p in folder.iterdir() if folder.is_dir() else ():
        m = rx.fullmatch(p.name)
        if m:
            out[int(m.group(1))] = p
    return out


def require_dir(path: Path, what: str) -> Path:
    if not path.exists():
        raise DataError(f"{what} {path} does not exist")
    if not path.is_dir():
        raise DataError(f"{what} {path} is not a folder")
    return path


def require_file(path: Path, named_by: str) -> Path:
    if not path.is_file():
        raise DataError(f"{named_by} names {path}, which does not exist")
    return path
