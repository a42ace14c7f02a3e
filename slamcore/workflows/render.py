"""`slam render RUN`: colour, depth and normal images from a run's field, at the run's own
poses, at the poses of a trajectory file, or along a fly-through between its keyframes.

Writes DIR/rgb/NNNNNN.png, DIR/depth/NNNNNN.png (16-bit, the sequence's depth scale),
DIR/normal/NNNNNN.png ((n + 1) / 2 of the camera-frame normal) and, with `video`,
DIR/render.mp4 (colour | depth side by side). One frame is held in memory at a time.

Convention: poses c2w (OpenCV axes), metres, in the run's world frame.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from numpy.typing import NDArray

from slamcore.checkpoint import RunFolder
from slamcore.config import SlamConfig
from slamcore.data.sequence import Sequence, frame_file
from slamcore.errors import ConfigError, RunFolderError
from slamcore.field.field import SceneField
from slamcore.formats.images import rgb_to_uint8, write_depth, write_rgb
from slamcore.formats.text import read_text
from slamcore.formats.trajectory import read_matrix_rows, read_tum
from slamcore.formats.video import Mp4Writer
from slamcore.geometry.lie import interpolate_poses
from slamcore.render.view import View, render_view
from slamcore.utils.runtime import resolve_device
from slamcore.workflows.mesh import load_field
from slamcore.workflows.progress import ProgressCallback, ProgressEvent, no_progress

log = logging.getLogger(__name__)

#: ProgressEvent.stage of `render_run`.
RENDER_STAGE = "render"


@dataclass(frozen=True)
class RenderOptions:
    """What `slam render` renders. `poses`: a TUM or Replica (traj.txt) trajectory file, else
    the run's poses.tum; `flythrough` > 0: that many poses between consecutive keyframes."""

    out: Path | None = None
    poses: Path | None = None
    flythrough: int = 0
    video: bool = False
    stride: int = 1
    normals: bool = True
    device: str = "auto"
    fps: float = 10.0


@dataclass(frozen=True)
class RenderResult:
    out_dir: Path
    frames: int
    empty: int  # cameras outside the scene bounds, written as empty images
    written: tuple[Path, ...]


def read_trajectory_file(path: Path) -> NDArray[np.float64]:
    """Poses of a TUM file (8 numbers a line) or a Replica/NICE-SLAM traj.txt (16 numbers a
    line), told apart by the first data line. Shape: (N, 4, 4) c2w."""
    for line in read_text(path, "trajectory file").splitlines():
        parts = line.split()
        if parts and not parts[0].startswith("#"):
            return read_matrix_rows(path) if len(parts) == 16 else read_tum(path).poses
    return read_tum(path).poses  # raises: no poses


def keyframe_poses(run: RunFolder) -> NDArray[np.float64]:
    """The final keyframe poses of a finished run. Shape: (K, 4, 4)."""
    path = run.file("keyframes.npz")
    if not path.is_file():
        raise RunFolderError(f"{run.path} has no keyframes.npz for a fly-through: finish the run")
    with np.load(path) as kf:
        return np.asarray(kf["poses"], dtype=np.float64)


def render_poses(run: RunFolder, opts: RenderOptions) -> NDArray[np.float64]:
    """The cameras to render. Shape: (N, 4, 4) c2w."""
    if opts.flythrough > 0:
        poses = torch.from_numpy(keyframe_poses(run))
        return interpolate_poses(poses, opts.flythrough).numpy()
    if opts.poses is not None:
        return read_trajectory_file(opts.poses)
    if not run.poses_path.is_file():
        raise RunFolderError(f"{run.path} has no poses.tum: give --poses TRAJ or run `slam run`")
    return read_tum(run.poses_path).poses


def outside_bounds(poses: NDArray[np.float64], bounds: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Cameras whose centre lies outside the scene bounds (or is not finite). Shape: (N,)."""
    c = poses[:, :3, 3]
    finite = np.isfinite(poses).all(axis=(1, 2))
    return ~finite | (c < bounds[0]).any(1) | (c > bounds[1]).any(1)


def _write_view(out: Path, i: int, view: View, depth_scale: float) -> None:
    name = frame_file(i)
    write_rgb(out / "rgb" / name, view.rgb.cpu().numpy())
    write_depth(out / "depth" / name, view.depth.cpu().numpy(), depth_scale)
    if view.normal is not None:
        n = view.normal.cpu().numpy()
        write_rgb(out / "normal" / name, np.where((np.abs(n).sum(-1) > 0)[..., None],
                                                  (n + 1) / 2, 0.0))


def depth_colours(depth: NDArray[np.float32], max_depth: float) -> NDArray[np.uint8]:
    """Depth as a turbo colour map over [0, max_depth] metres, black where 0 (invalid).
    Shape: (H, W) -> (H, W, 3) RGB uint8."""
    scaled = np.clip(depth / max_depth * 255.0, 0, 255).astype(np.uint8)
    rgb = np.asarray(cv2.cvtColor(cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO),
                                  cv2.COLOR_BGR2RGB), dtype=np.uint8)
    rgb[depth <= 0] = 0
    return rgb


def _empty_view(h: int, w: int, normals: bool) -> View:
    return View(rgb=torch.zeros(h, w, 3), depth=torch.zeros(h, w),
                normal=torch.zeros(h, w, 3) if normals else None)


def render_run(run_dir: Path, opts: RenderOptions,
               progress: ProgressCallback = no_progress) -> RenderResult:
    """Render every requested camera of a run folder to images (and a video)."""
    if opts.stride < 1:
        raise ConfigError(f"--stride must be at least 1, got {opts.stride}")
    run = RunFolder(run_dir)
    cfg = run.read_manifest().slam_config()
    field, seq = load_field(run, resolve_device(opts.device))
    poses = render_poses(run, opts)
    out = Path(opts.out or run.path / "render")
    return _render_all(field, seq, cfg, poses, out, opts, progress)


def _render_all(field: SceneField, seq: Sequence, cfg: SlamConfig,
                poses: NDArray[np.float64],
                out: Path, opts: RenderOptions, progress: ProgressCallback) -> RenderResult:
    device = next(field.parameters()).device
    intr = seq.intrinsics
    h, w = len(range(0, intr.height, opts.stride)), len(range(0, intr.width, opts.stride))
    empty = outside_bounds(poses, field.bounds.cpu().double().numpy())
    if empty.any():
        log.warning("%d of %d cameras lie outside the scene bounds (first: %d): rendered empty",
                    int(empty.sum()), len(poses), int(np.argmax(empty)))
    video = Mp4Writer(out / "render.mp4", opts.fps) if opts.video else None
    for i, pose in enumerate(poses):
        if empty[i]:
            view = _empty_view(h, w, opts.normals)
        else:
            c2w = torch.from_numpy(pose).to(device, torch.float32)
            view = render_view(field, intr, c2w, cfg.render, cfg.field.truncation,
                               opts.stride, normals=opts.normals)
        _write_view(out, i, view, seq.meta.depth_scale)
        if video is not None:
            colour = rgb_to_uint8(view.rgb.cpu().numpy())
            video.write(np.concatenate([colour, depth_colours(view.depth.cpu().numpy(),
                                                              cfg.render.far)], axis=1))
        progress(ProgressEvent(stage=RENDER_STAGE, done=i + 1, total=len(poses)))
    written = [out / k for k in ("rgb", "depth", "normal") if (out / k).is_dir()]
    if video is not None:
        written.append(video.close())
    return RenderResult(out, len(poses), int(empty.sum()), tuple(written))
