"""A plain folder from a user's own camera: a colour folder (`rgb/`, `color/`, `colour/`,
`image/` or `images/`) and a `depth/` folder of 16-bit PNGs, matched by sorted file name;
intrinsics from flags; an optional TUM trajectory with one pose per frame, in order.

Convention: trajectory c2w, OpenCV camera axes, metres; without a trajectory the
timestamps are the frame indices; depth defaults to 1000 units per metre (millimetres).
"""

from __future__ import annotations

from pathlib import Path

from slamcore.data.parsers.common import ParserOptions, RawFrame, RawSequence, require_dir
from slamcore.errors import DataError
from slamcore.formats.images import read_depth_units
from slamcore.formats.trajectory import read_tum
from slamcore.geometry.intrinsics import Intrinsics

COLOR_DIRS = ("rgb", "color", "colour", "image", "images")
DEPTH_SCALE = 1000.0
_EXTS = {".png", ".jpg", ".jpeg"}


def color_dir(path: Path) -> Path | None:
    return next((path / d for d in COLOR_DIRS if (path / d).is_dir()), None)


def is_folder(path: Path) -> bool:
    return color_dir(path) is not None and (path / "depth").is_dir()


def _images(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in _EXTS)


def _intrinsics(opts: ParserOptions, width: int, height: int, root: Path) -> Intrinsics:
    if opts.fx is None:
        raise DataError(f"{root}: a plain image folder needs the camera: pass --fx (and --fy, "
                        "--cx, --cy; they default to fx and the image centre)")
    return Intrinsics(width, height, float(opts.fx), float(opts.fy or opts.fx),
                      float((width - 1) / 2 if opts.cx is None else opts.cx),
                      float((height - 1) / 2 if opts.cy is None else opts.cy))


def parse_folder(root: Path, opts: ParserOptions) -> RawSequence:
    """Read a colour + depth image folder."""
    require_dir(root, "image folder")
    cdir = color_dir(root)
    if cdir is None or not (root / "depth").is_dir():
        raise DataError(f"{root} needs a colour folder ({', '.join(COLOR_DIRS)}) and a depth "
                        "folder")
    colors, depths = _images(cdir), _images(root / "depth")
    if not colors:
        raise DataError(f"{cdir} holds no .png/.jpg images")
    if len(colors) != len(depths):
        raise DataError(f"{cdir} holds {len(colors)} images but {root / 'depth'} holds "
                        f"{len(depths)}: they must pair up one to one")
    stamps: list[float] = [float(i) for i in range(len(colors))]
    poses: list = [None] * len(colors)
    if opts.trajectory is not None:
        traj = read_tum(opts.trajectory)
        if len(traj) != len(colors):
            raise DataError(f"{opts.trajectory} holds {len(traj)} poses but {cdir} holds "
                            f"{len(colors)} images (one pose per frame, in order)")
        stamps, poses = [float(t) for t in traj.timestamps], list(traj.poses)
    units = read_depth_units(depths[0])
    intr = _intrinsics(opts, units.shape[1], units.shape[0], root)
    frames = tuple(RawFrame(c, d, t, p) for c, d, t, p in zip(colors, depths, stamps, poses))
    return RawSequence(name=root.resolve().name, source_format="folder", root=root,
                       intrinsics=intr, depth_scale=opts.depth_scale or DEPTH_SCALE,
                       frames=frames, has_timestamps=opts.trajectory is not None)
