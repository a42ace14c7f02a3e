"""Where `slam prepare`'s frames come from, before preprocessing: a parsed dataset, a ROS
recording, the synthetic generator, or a mesh ray-cast along a trajectory; and the options
that choose them (`PrepareOptions`, every `slam prepare` flag)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from slamcore.data.frame import Frame
from slamcore.data.meshrender import (
    MESH_SUFFIXES,
    REPLICA_CAMERA,
    REPLICA_DEPTH_SCALE,
    MeshSequence,
    has_times,
    read_trajectory,
    vertex_colors_or_grey,
)
from slamcore.data.parsers import ParserOptions, RawSequence
from slamcore.data.parsers.common import DEFAULT_FPS, apply_camera_flags
from slamcore.data.preprocess import parse_size
from slamcore.data.realsense.recording import RecordedFrames
from slamcore.data.rosbag.sequence import BagSequence
from slamcore.errors import ConfigError, DataError
from slamcore.formats.images import DEPTH_MAX_UNITS
from slamcore.formats.ply import read_ply
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh

SYNTHETIC_FRAMES = 100
SYNTHETIC_DEPTH_SCALE = 5000.0


@dataclass(frozen=True)
class PrepareOptions:
    """Every `slam prepare` option, as the user gave it (strings are parsed by `prepare`).

    `frames` is START:STOP:STEP for datasets and a frame count for `synthetic`; `resize` is
    WxH (for `synthetic`: the rendered size); `crop` N or L,T,R,B pixel margins; `bounds`
    XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX metres. Convention: depth limits in metres, 0 = none."""

    frames: str | None = None
    resize: str | None = None
    crop: str | None = None
    depth_min: float = 0.0
    depth_max: float = 0.0
    border: int = 0
    mask_invalid: bool = True
    denoise: str = "none"
    flying_pixels: bool = False
    flying_threshold: float = 0.05
    color_normalization: bool = False
    noise: bool = False
    seed: int = 0
    bounds: str | None = None
    bounds_padding: float = 0.1
    fx: float | None = None
    fy: float | None = None
    cx: float | None = None
    cy: float | None = None
    depth_scale: float | None = None
    trajectory: Path | None = None
    tum_camera: str | None = None
    undistort: bool = True
    scene: str | None = None
    size: str | None = None  # render: WxH before --resize (default Replica's 1200x680)
    #: False: leave the source's ground-truth poses (and mesh) out, as a user's own recording
    #: has none: no groundtruth.tum, bounds from the first frame, the run starts at identity.
    keep_poses: bool = True
    #: The frame rate of a source without timestamps (7-Scenes, Replica, ScanNet, a plain
    #: folder, a rendered 4x4 trajectory); None: DEFAULT_FPS (30 Hz).
    fps: float | None = None
    rgb_topic: str | None = None
    depth_topic: str | None = None
    info_topic: str | None = None
    pose_topic: str | None = None


@dataclass(frozen=True)
class Source:
    """A frame source before preprocessing (a parsed dataset or the generator's frames)."""

    name: str
    source_format: str
    root: str
    intrinsics: Intrinsics
    load: Callable[[int], Frame]
    has_pose: list[bool]
    depth_scale: float
    mesh: TriangleMesh | None = None
    bounds: NDArray[np.float64] | None = None
    undistorted: bool = False
    color_resized: bool = False
    bounds_origin: str = "generator"
    rendered: MeshSequence | None = None
    resize: tuple[int, int] | None = None  # size rendered at, when --resize renders directly
    assumed_fps: float | None = None  # the rate given to a source without timestamps


def synthetic_scenes() -> list[str]:
    """Scene names of the synthetic generator."""
    from slamcore.data.synthetic import scene_names

    return scene_names()


def parser_options(opts: PrepareOptions) -> ParserOptions:
    return ParserOptions(fx=opts.fx, fy=opts.fy, cx=opts.cx, cy=opts.cy,
                         depth_scale=opts.depth_scale, trajectory=opts.trajectory,
                         tum_camera=opts.tum_camera, undistort=opts.undistort)


def _read_mesh(path: Path | None) -> TriangleMesh | None:
    return None if path is None else _load_mesh(path)


def _load_mesh(path: Path) -> TriangleMesh:
    mesh = read_ply(path)
    if mesh.is_empty:
        raise DataError(f"ground-truth mesh {path} holds no triangles")
    return mesh


def dataset_source(raw: RawSequence, fps: float | None = None) -> Source:
    """A parsed dataset as a frame source; a source without timestamps gets frame k at
    k / fps seconds."""
    raw = raw.timed(fps)
    return Source(name=raw.name, source_format=raw.source_format, root=str(raw.root.resolve()),
                   intrinsics=raw.intrinsics, load=raw.load,
                   has_pose=[f.pose is not None for f in raw.frames],
                   depth_scale=raw.depth_scale, mesh=_read_mesh(raw.gt_mesh),
                   undistorted=raw.distortion is not None,
                   color_resized=raw.color_to_depth_size, assumed_fps=raw.assumed_fps)


def bag_source(bag: BagSequence) -> Source:
    return Source(name=bag.path.resolve().stem, source_format="rosbag",
                   root=str(bag.path.resolve()), intrinsics=bag.intrinsics, load=bag.load,
                   has_pose=[f.pose is not None for f in bag.frames],
                   depth_scale=bag.depth_scale, undistorted=bag.distortion is not None)


def realsense_source(frames: RecordedFrames) -> Source:
    """A RealSense recording (no poses: bounds from its first frame); intrinsics and depth
    units are the recorded device's."""
    path = frames.path.resolve()
    return Source(name=path.stem, source_format="realsense", root=str(path),
                  intrinsics=frames.info.intrinsics, load=frames.load,
                  has_pose=[False] * len(frames), depth_scale=frames.info.depth_scale)


def synthetic_source(opts: PrepareOptions) -> Source:
    from slamcore.data.synthetic import generate_sequence

    scene = opts.scene or synthetic_scenes()[0]
    if scene not in synthetic_scenes():
        raise ConfigError(f"unknown synthetic scene '{scene}' "
                          f"(valid: {', '.join(synthetic_scenes())})")
    try:
        n = int(opts.frames) if opts.frames else SYNTHETIC_FRAMES
    except ValueError:
        raise ConfigError(f"--frames '{opts.frames}' must be a frame count for synthetic") from None
    width, height = parse_size(opts.resize) if opts.resize else (640, 480)
    syn = generate_sequence(scene, n, opts.seed, opts.noise, width, height)
    frames = syn.frames
    return Source(name=syn.name, source_format="synthetic", root=f"synthetic:{scene}",
                   intrinsics=syn.intrinsics, load=lambda i: frames[i],
                   has_pose=[True] * len(frames),
                   depth_scale=SYNTHETIC_DEPTH_SCALE, mesh=syn.mesh,
                   bounds=np.asarray(syn.bounds, dtype=np.float64))


def is_mesh_source(source: Path | str) -> bool:
    """Whether `source` names a mesh file (then its kind is `render`)."""
    path = Path(source)
    return path.suffix.lower() in MESH_SUFFIXES and path.is_file()


def _render_intrinsics(opts: PrepareOptions) -> Intrinsics:
    intr = REPLICA_CAMERA
    if opts.size:
        width, height = parse_size(opts.size, "--size")
        intr = intr.resized(width, height) if (width, height) != (intr.width, intr.height) \
            else intr
    intr = apply_camera_flags(intr, parser_options(opts))
    return intr.resized(*parse_size(opts.resize)) if opts.resize else intr


def render_source(mesh_path: Path, opts: PrepareOptions) -> Source:
    """Frames ray-cast from the mesh at `mesh_path` along `opts.trajectory`."""
    if opts.trajectory is None:
        raise ConfigError(f"rendering {mesh_path} needs --trajectory FILE (the camera path)")
    mesh = _load_mesh(Path(mesh_path))
    traj = read_trajectory(opts.trajectory, opts.fps)
    assumed = None if has_times(opts.trajectory) else (opts.fps or DEFAULT_FPS)
    intr = _render_intrinsics(opts)
    scale = opts.depth_scale or REPLICA_DEPTH_SCALE
    rendered = MeshSequence(vertex_colors_or_grey(mesh, mesh_path), traj, intr,
                            max_depth=DEPTH_MAX_UNITS / scale)
    cams = traj.positions
    lo = np.minimum(mesh.bounds()[0], cams.min(0)) - opts.bounds_padding
    hi = np.maximum(mesh.bounds()[1], cams.max(0)) + opts.bounds_padding
    return Source(name=Path(mesh_path).stem, source_format="render",
                   root=str(Path(mesh_path).resolve()), intrinsics=intr, load=rendered.frame,
                   has_pose=[True] * len(traj), depth_scale=scale, mesh=mesh,
                   bounds=np.stack([lo, hi]), bounds_origin="mesh", rendered=rendered,
                   resize=parse_size(opts.resize) if opts.resize else None,
                   assumed_fps=assumed)




def without_poses(src: Source) -> Source:
    """`src` as a recording without ground truth: no poses, no mesh, no bounds from them."""
    load = src.load
    return dataclasses.replace(
        src, load=lambda i: dataclasses.replace(load(i), gt_pose=None),
        has_pose=[False] * len(src.has_pose), mesh=None, bounds=None)
