"""ScanNet as exported by SensReader: `color/<n>.jpg`, `depth/<n>.png` (16-bit mm),
`pose/<n>.txt` (4x4 c2w; `-inf` marks an invalid pose), `intrinsic/intrinsic_depth.txt`.

Colour (1296x968) is resized to the depth size (640x480) and the depth intrinsics are used,
as NICE-SLAM and Co-SLAM do.

Convention: poses c2w, OpenCV camera axes, metres; depth PNGs in millimetres; timestamps are
the frame numbers.
"""

from __future__ import annotations

import logging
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
from slamcore.formats.images import read_depth_units

log = logging.getLogger(__name__)

DEPTH_SCALE = 1000.0


def is_scannet(path: Path) -> bool:
    return all((path / sub).is_dir() for sub in ("color", "depth", "pose")) and \
        (path / "intrinsic").is_dir()


def parse_scannet(root: Path, opts: ParserOptions) -> RawSequence:
    """Read a SensReader export folder."""
    for sub in ("color", "depth", "pose", "intrinsic"):
        require_dir(root / sub, "ScanNet folder")
    colors = numbered_files(root / "color", r"(\d+)\.(?:jpg|png)")
    if not colors:
        raise DataError(f"{root / 'color'} holds no <n>.jpg colour images")
    depths = numbered_files(root / "depth", r"(\d+)\.png")
    if len(depths) != len(colors):
        raise DataError(f"{root / 'color'} holds {len(colors)} images but {root / 'depth'} "
                        f"holds {len(depths)}")
    frames = []
    for n in sorted(colors):
        depth = require_file(root / "depth" / f"{n}.png", f"colour image {colors[n]}")
        pose_path = require_file(root / "pose" / f"{n}.txt", f"colour image {colors[n]}")
        pose = checked_pose(read_matrix_text(pose_path, 4, 4), str(pose_path))
        frames.append(RawFrame(colors[n], depth, float(n), pose))
    invalid = sum(f.pose is None for f in frames)
    if invalid:
        log.info("%s: %d of %d poses are invalid (inf) and are marked so", root, invalid,
                 len(frames))
    k = read_matrix_text(root / "intrinsic" / "intrinsic_depth.txt", 4, 4)
    units = read_depth_units(frames[0].depth_path)
    intr = intrinsics_from_matrix(k, width=units.shape[1], height=units.shape[0])
    return RawSequence(name=root.resolve().name, source_format="scannet", root=root,
                       intrinsics=apply_camera_flags(intr, opts),
                       depth_scale=opts.depth_scale or DEPTH_SCALE, frames=tuple(frames),
                       color_to_depth_size=True, has_timestamps=False)
