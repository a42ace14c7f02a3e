"""7-Scenes / 3DMatch layout: `frame-000000.color.(png|jpg)`, `frame-000000.depth.png`
(16-bit mm, 65535 = invalid), `frame-000000.pose.txt` (4x4 c2w); intrinsics from a
`camera-intrinsics.txt` (3x3 K) in the folder or its parent, else fx = fy = 585,
c = (320, 240) (7-Scenes' published values), each overridable by flags.

Convention: poses c2w, OpenCV camera axes, metres; timestamps are the frame numbers.
"""

from __future__ import annotations

from pathlib import Path

from slamcore.data.parsers.common import (
    ParserOptions,
    RawFrame,
    RawSequence,
    apply_camera_flags,
    checked_pose,
    intrinsics_from_matrix,
    numbered_files,
    read_matrix_text,
    require_dir,
    require_file,
)
from slamcore.errors import DataError
from slamcore.formats.images import DEPTH_MAX_UNITS, read_depth_units
from slamcore.geometry.intrinsics import Intrinsics

DEPTH_SCALE = 1000.0
_COLOR = r"frame-(\d+)\.color\.(?:png|jpg)"


def is_sevenscenes(path: Path) -> bool:
    return bool(numbered_files(path, _COLOR))


def _intrinsics(root: Path, width: int, height: int) -> Intrinsics:
    for path in (root / "camera-intrinsics.txt", root.parent / "camera-intrinsics.txt"):
        if path.is_file():
            return intrinsics_from_matrix(read_matrix_text(path, 3, 3), width, height)
    return Intrinsics(width, height, 585.0, 585.0, 320.0, 240.0)


def _frames(root: Path, colors: dict[int, Path]) -> tuple[RawFrame, ...]:
    has_poses = any(root.glob("frame-*.pose.txt"))
    frames = []
    for n in sorted(colors):
        stem = f"frame-{n:06d}"
        depth = require_file(root / f"{stem}.depth.png", f"colour image {colors[n]}")
        pose = None
        if has_poses:
            path = require_file(root / f"{stem}.pose.txt", f"colour image {colors[n]}")
            pose = checked_pose(read_matrix_text(path, 4, 4), str(path))
        frames.append(RawFrame(colors[n], depth, float(n), pose))
    return tuple(frames)


def parse_sevenscenes(root: Path, opts: ParserOptions) -> RawSequence:
    """Read one 7-Scenes sequence folder (`seq-01/`)."""
    require_dir(root, "7-Scenes folder")
    colors = numbered_files(root, _COLOR)
    if not colors:
        seqs = sorted(p.name for p in root.glob("seq-*") if p.is_dir())
        hint = f"; pick one of its sequences: {', '.join(seqs)}" if seqs else ""
        raise DataError(f"{root} holds no frame-*.color.png images{hint}")
    frames = _frames(root, colors)
    units = read_depth_units(frames[0].depth_path)
    intr = _intrinsics(root, units.shape[1], units.shape[0])
    return RawSequence(name=root.resolve().name, source_format="sevenscenes", root=root,
                       intrinsics=apply_camera_flags(intr, opts),
                       depth_scale=opts.depth_scale or DEPTH_SCALE, frames=frames,
                       depth_invalid_units=DEPTH_MAX_UNITS, has_timestamps=False)
