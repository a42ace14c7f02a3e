"""Replica in the NICE-SLAM layout: `results/frame000000.jpg`, `results/depth000000.png`,
`traj.txt` (16 numbers a line: the flattened c2w of frame i on line i+1), an optional
`cam_params.json` and a ground-truth mesh `<scene>_mesh.ply` beside the scene folder.

Convention: `traj.txt` is c2w with OpenCV camera axes in metres (used as is); depth PNGs
hold 6553.5 units per metre; timestamps are the frame numbers (Replica has none).
"""

from __future__ import annotations

import json
from pathlib import Path

from slamcore.data.parsers.common import (
    ParserOptions,
    RawFrame,
    RawSequence,
    apply_camera_flags,
    checked_pose,
    numbered_files,
    require_dir,
)
from slamcore.errors import DataError, FormatError
from slamcore.formats.trajectory import read_matrix_rows
from slamcore.geometry.intrinsics import Intrinsics

DEFAULT_CAMERA = Intrinsics(width=1200, height=680, fx=600.0, fy=600.0, cx=599.5, cy=339.5)
DEPTH_SCALE = 6553.5
_COLOR = r"frame(\d+)\.(?:jpg|png)"
_DEPTH = r"depth(\d+)\.png"


def is_replica(path: Path) -> bool:
    return (path / "traj.txt").is_file() and bool(numbered_files(path / "results", _COLOR))


def _cam_params(root: Path) -> tuple[Intrinsics, float]:
    for path in (root / "cam_params.json", root.parent / "cam_params.json"):
        if not path.is_file():
            continue
        try:
            cam = json.loads(path.read_text())["camera"]
            return Intrinsics(width=int(cam["w"]), height=int(cam["h"]), fx=float(cam["fx"]),
                              fy=float(cam["fy"]), cx=float(cam["cx"]),
                              cy=float(cam["cy"])), float(cam.get("scale", DEPTH_SCALE))
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise FormatError(f"{path}: expected {{'camera': {{w, h, fx, fy, cx, cy, scale}}}} "
                              f"({exc!r})") from None
    return DEFAULT_CAMERA, DEPTH_SCALE


def find_mesh(root: Path) -> Path | None:
    """The scene's GT mesh: ../<scene>_mesh.ply, <scene>_mesh.ply or mesh.ply inside."""
    name = root.resolve().name
    for path in (root.parent / f"{name}_mesh.ply", root / f"{name}_mesh.ply", root / "mesh.ply"):
        if path.is_file():
            return path
    found = sorted(root.glob("*_mesh.ply"))
    return found[0] if found else None


def _matched_files(results: Path) -> list[tuple[int, Path, Path]]:
    colors, depths = numbered_files(results, _COLOR), numbered_files(results, _DEPTH)
    if not colors:
        raise DataError(f"{results} holds no frame*.jpg colour images")
    for n in sorted(colors):
        if n not in depths:
            raise DataError(f"colour image {colors[n]} has no depth image "
                            f"{results / f'depth{n:06d}.png'}")
    for n in sorted(depths):
        if n not in colors:
            raise DataError(f"depth image {depths[n]} has no colour image frame{n:06d}.jpg")
    return [(n, colors[n], depths[n]) for n in sorted(colors)]


def parse_replica(root: Path, opts: ParserOptions) -> RawSequence:
    """Read one Replica scene folder (the one holding `results/` and `traj.txt`)."""
    require_dir(root, "Replica scene folder")
    require_dir(root / "results", "Replica results folder")
    files = _matched_files(root / "results")
    traj_path = root / "traj.txt"
    poses = read_matrix_rows(traj_path)
    if files[-1][0] >= len(poses):
        raise DataError(f"{traj_path} has {len(poses)} poses but frame {files[-1][0]} exists "
                        f"({files[-1][1]})")
    intr, scale = _cam_params(root)
    frames = tuple(
        RawFrame(rgb, depth, float(n), checked_pose(poses[n], f"{traj_path}:{n + 1}"))
        for n, rgb, depth in files)
    for (n, _, _), frame in zip(files, frames):
        if frame.pose is None:
            raise FormatError(f"{traj_path}:{n + 1}: NaN or infinite value in the pose")
    return RawSequence(name=root.resolve().name, source_format="replica", root=root,
                       intrinsics=apply_camera_flags(intr, opts),
                       depth_scale=opts.depth_scale or scale, frames=frames,
                       gt_mesh=find_mesh(root), has_timestamps=False)
