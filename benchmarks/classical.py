"""Open3D's classical RGB-D pipeline, the peer of the neural system: frame-to-frame tensor
RGB-D odometry (point-to-plane by default) composed into a trajectory, and TSDF integration
into the tensor VoxelBlockGrid (2 cm voxels; the legacy ScalableTSDFVolume returned empty
meshes here, DESIGN.md section 9), over a prepared sequence read at an optional working size.

    python -m benchmarks.classical SEQUENCE [--resize 320x240] [--frames N] [-o OUT_DIR]
        [--method point_to_plane|hybrid] [--iterations 10] [--voxel 0.02] [--no-tsdf]

Writes OUT_DIR/poses.tum and OUT_DIR/mesh.ply; prints fps (wall clock, frame loading
included, like `slam run`) and the ATE RMSE when the sequence has ground truth.

Other benchmarks import it as a module of the package:

    from benchmarks import classical
    result = classical.run_classical(Sequence(path).resized(320, 240))

Convention: poses are c2w 4x4 (OpenCV axes), metres; the first frame starts at its
ground-truth pose when there is one (as `slam run` does), identity otherwise.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import open3d as o3d
import open3d.core as o3c
from numpy.typing import NDArray

from slamcore.data.sequence import Sequence
from slamcore.eval.trajectory import ate
from slamcore.formats.ply import write_ply
from slamcore.formats.trajectory import Trajectory, write_tum
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.slam.frontend import OdometrySettings, intrinsic_matrix, rgbd_odometry, to_rgbd


@dataclass(frozen=True)
class ClassicalOptions:
    """Peer settings. Convention: voxel, truncation and depth limits in metres."""

    method: str = "point_to_plane"
    iterations: int = 10  # coarsest pyramid level (then half, a quarter): Open3D's [10, 5, 3]
    depth_max: float = 5.0  # odometry
    tsdf_depth_max: float = 5.0  # integration (speed.py: the SLAM preset's far plane)
    voxel: float = 0.02
    trunc_voxels: float = 8.0  # TSDF truncation in voxels (Open3D's default: 16 cm at 2 cm)
    block_count: int = 40_000
    tsdf: bool = True
    min_fitness: float = 0.3


@dataclass(frozen=True)
class ClassicalResult:
    """Trajectory, mesh and timing. `failures`: frames where odometry fell back to constant
    velocity."""

    trajectory: Trajectory
    mesh: TriangleMesh | None
    frames: int
    duration_s: float
    odometry_s: float
    integration_s: float
    failures: int
    first_s: float  # wall time of the first frame (loading + integration)

    @property
    def fps(self) -> float:
        return self.frames / self.duration_s if self.duration_s > 0 else float("nan")


def new_grid(opts: ClassicalOptions) -> o3d.t.geometry.VoxelBlockGrid:
    return o3d.t.geometry.VoxelBlockGrid(
        attr_names=("tsdf", "weight", "color"),
        attr_dtypes=(o3c.float32, o3c.float32, o3c.float32),
        attr_channels=[o3c.SizeVector([c]) for c in (1, 1, 3)], voxel_size=opts.voxel, block_resolution=16,
        block_count=opts.block_count, device=o3c.Device("CPU:0"))


def integrate(grid: o3d.t.geometry.VoxelBlockGrid, image: o3d.t.geometry.RGBDImage,
              intrinsic: o3c.Tensor, c2w: NDArray[np.float64], opts: ClassicalOptions) -> None:
    """Fuse one frame (depth in metres) seen from camera pose `c2w` (4, 4)."""
    extrinsic = o3c.Tensor(np.linalg.inv(c2w))  # world -> camera
    blocks = grid.compute_unique_block_coordinates(image.depth, intrinsic, extrinsic, 1.0,
                                                   opts.tsdf_depth_max, opts.trunc_voxels)
    grid.integrate(blocks, image.depth, image.color, intrinsic, intrinsic, extrinsic, 1.0,
                   opts.tsdf_depth_max, opts.trunc_voxels)


def grid_mesh(grid: o3d.t.geometry.VoxelBlockGrid) -> TriangleMesh:
    """The grid's zero level set as a `TriangleMesh` (uint8 vertex colours)."""
    mesh = grid.extract_triangle_mesh().to_legacy()
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    colors = None
    if mesh.has_vertex_colors():
        colors = (np.clip(np.asarray(mesh.vertex_colors), 0, 1) * 255).round().astype(np.uint8)
    return TriangleMesh(verts, np.asarray(mesh.triangles, dtype=np.int64), colors)


def _first_pose(seq: Sequence) -> NDArray[np.float64]:
    gt = seq.gt_poses
    if gt is not None and np.isfinite(gt[0]).all():
        return gt[0]
    return np.eye(4)


def run_classical(seq: Sequence, opts: ClassicalOptions = ClassicalOptions(),
                  frames: int | None = None) -> ClassicalResult:
    """Odometry + TSDF over the first `frames` frames of `seq` (all by default)."""
    n = len(seq) if frames is None else min(frames, len(seq))
    settings = OdometrySettings(opts.method, opts.iterations, opts.depth_max, opts.min_fitness)
    intrinsic = intrinsic_matrix(seq.intrinsics)
    grid = new_grid(opts) if opts.tsdf else None
    poses = [_first_pose(seq)]
    prev, motion, failures, t_odo, t_tsdf, first = None, np.eye(4), 0, 0.0, 0.0, 0.0
    start = time.perf_counter()
    for i in range(n):
        frame = seq.frame(i)
        image = to_rgbd(frame.rgb, frame.depth)
        t0 = time.perf_counter()
        if prev is not None:
            est = rgbd_odometry(prev, image, seq.intrinsics, motion, settings)
            failures += not est.ok
            motion = est.relative  # on failure: the previous motion (constant velocity)
            poses.append(poses[-1] @ motion)
        t1 = time.perf_counter()
        if grid is not None:
            integrate(grid, image, intrinsic, poses[-1], opts)
        t_odo, t_tsdf = t_odo + t1 - t0, t_tsdf + time.perf_counter() - t1
        prev = image
        first = first or time.perf_counter() - start
    duration = time.perf_counter() - start
    mesh = grid_mesh(grid) if grid is not None else None
    traj = Trajectory(seq.timestamps[:n].astype(np.float64), np.stack(poses))
    return ClassicalResult(traj, mesh, n, duration, t_odo, t_tsdf, failures, first)


def run_dense_slam(seq: Sequence, opts: ClassicalOptions = ClassicalOptions(),
                   frames: int | None = None) -> ClassicalResult:
    """Open3D's frame-to-model dense SLAM (open3d.t.pipelines.slam, KinectFusion's loop):
    each frame is aligned by projective point-to-plane odometry to the TSDF model ray-cast
    at the previous pose, then fused into it. Failed alignments keep the previous pose."""
    n = len(seq) if frames is None else min(frames, len(seq))
    intr, device = seq.intrinsics, o3c.Device("CPU:0")
    matrix = intrinsic_matrix(intr)
    pose = _first_pose(seq)
    model = o3d.t.pipelines.slam.Model(opts.voxel, 16, opts.block_count, o3c.Tensor(pose),
                                       device)
    frame = o3d.t.pipelines.slam.Frame(intr.height, intr.width, matrix, device)
    raycast = o3d.t.pipelines.slam.Frame(intr.height, intr.width, matrix, device)
    criteria = [o3d.t.pipelines.odometry.OdometryConvergenceCriteria(k)
                for k in (opts.iterations, max(1, opts.iterations // 2),
                          max(1, opts.iterations // 4))]
    poses, failures, t_odo, t_tsdf = [], 0, 0.0, 0.0
    start = time.perf_counter()
    for i in range(n):
        loaded = seq.frame(i)
        image = to_rgbd(loaded.rgb, loaded.depth)
        frame.set_data_from_image("depth", image.depth)
        frame.set_data_from_image("color", image.color)
        t0 = time.perf_counter()
        if i > 0:
            try:
                result = model.track_frame_to_model(
                    frame, raycast, 1.0, opts.depth_max, 0.07,
                    o3d.t.pipelines.odometry.Method.PointToPlane, criteria)
                pose = pose @ result.transformation.numpy()
            except RuntimeError:
                failures += 1
        poses.append(pose.copy())
        t1 = time.perf_counter()
        model.update_frame_pose(i, o3c.Tensor(pose))
        model.integrate(frame, 1.0, opts.tsdf_depth_max, opts.trunc_voxels)
        model.synthesize_model_frame(raycast, 1.0, 0.1, opts.depth_max, opts.trunc_voxels,
                                     False)
        t_odo, t_tsdf = t_odo + t1 - t0, t_tsdf + time.perf_counter() - t1
    duration = time.perf_counter() - start
    traj = Trajectory(seq.timestamps[:n].astype(np.float64), np.stack(poses))
    return ClassicalResult(traj, None, n, duration, t_odo, t_tsdf, failures, 0.0)


def write_outputs(result: ClassicalResult, out_dir: Path) -> list[Path]:
    """OUT_DIR/poses.tum and (with TSDF) OUT_DIR/mesh.ply."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [write_tum(out_dir / "poses.tum", result.trajectory)]
    if result.mesh is not None and not result.mesh.is_empty:
        written.append(write_ply(out_dir / "mesh.ply", result.mesh))
    return written


def ate_rmse(seq: Sequence, traj: Trajectory) -> float | None:
    """ATE RMSE (m, rigid alignment) of `traj` against the sequence's ground truth."""
    gt = seq.gt_trajectory()
    return None if gt is None else ate(gt, traj).rmse


def parse_size(text: str | None) -> tuple[int, int] | None:
    if not text:
        return None
    w, h = text.lower().split("x")
    return int(w), int(h)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sequence", type=Path)
    ap.add_argument("--resize", default=None, help="working size WxH, e.g. 320x240")
    ap.add_argument("--frames", type=int, default=None)
    ap.add_argument("-o", "--out", type=Path, default=Path("slam-out/classical"))
    ap.add_argument("--method", default="point_to_plane")
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--voxel", type=float, default=0.02)
    ap.add_argument("--depth-max", type=float, default=5.0, help="odometry depth limit (m)")
    ap.add_argument("--tsdf-depth-max", type=float, default=5.0, help="TSDF depth limit (m)")
    ap.add_argument("--no-tsdf", action="store_true")
    args = ap.parse_args(argv)
    seq = Sequence(args.sequence)
    size = parse_size(args.resize)
    if size is not None:
        seq = seq.resized(*size)
    opts = ClassicalOptions(method=args.method, iterations=args.iterations, voxel=args.voxel,
                            depth_max=args.depth_max, tsdf_depth_max=args.tsdf_depth_max,
                            tsdf=not args.no_tsdf)
    result = run_classical(seq, opts, args.frames)
    for path in write_outputs(result, args.out):
        print(f"wrote {path}")
    err = ate_rmse(seq, result.trajectory)
    print(f"{result.frames} frames {seq.intrinsics.width}x{seq.intrinsics.height}: "
          f"{result.fps:.1f} fps ({1000 * result.odometry_s / result.frames:.1f} ms odometry, "
          f"{1000 * result.integration_s / result.frames:.1f} ms TSDF per frame), "
          f"{result.failures} odometry failures, ATE RMSE "
          + (f"{100 * err:.2f} cm" if err is not None else "n/a (no ground truth)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
