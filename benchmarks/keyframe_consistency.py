"""Does the final refinement make the keyframes agree with each other, and with the ground
truth? For a finished `slam run` folder whose refinement moved the keyframes, prints for the
poses before it (poses_before_refinement.tum) and after it (poses.tum): the ATE RMSE against
the sequence's ground truth, and how well the depth clouds of every non-adjacent keyframe pair
that overlaps meet at those poses (Open3D's evaluate_registration: fitness = share of points
with a partner within --distance, inlier RMSE), a measure that uses only the camera's data.

    python benchmarks/keyframe_consistency.py RUN [RUN...] [--distance 0.03]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import open3d as o3d
import torch

from slamcore.checkpoint import RunFolder
from slamcore.data.sequence import Sequence
from slamcore.eval.trajectory import ate
from slamcore.formats.trajectory import read_tum
from slamcore.geometry.rays import backproject


def depth_cloud(seq: Sequence, index: int, stride: int = 4) -> o3d.geometry.PointCloud:
    """Frame `index`'s depth points (every `stride`-th pixel) in its camera frame, 2 cm voxels."""
    full = seq.frame(index).depth
    depth = np.zeros_like(full)
    depth[::stride, ::stride] = full[::stride, ::stride]
    points = backproject(seq.intrinsics, torch.from_numpy(depth).double()).numpy()
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    return cloud.voxel_down_sample(0.02)


def agreement(clouds: dict[int, o3d.geometry.PointCloud], frames: np.ndarray,
              poses: np.ndarray, distance: float, min_fitness: float = 0.3
              ) -> tuple[int, float, float]:
    """Pairs counted, mean fitness, mean inlier RMSE (m) over the non-adjacent keyframe pairs
    whose clouds overlap (fitness above `min_fitness`) at `poses` (c2w of every frame)."""
    fits, rmses = [], []
    for a in range(len(frames)):
        for b in range(a + 2, len(frames)):
            a_to_b = np.linalg.inv(poses[frames[b]]) @ poses[frames[a]]
            r = o3d.pipelines.registration.evaluate_registration(
                clouds[int(frames[a])], clouds[int(frames[b])], distance, a_to_b)
            if r.fitness > min_fitness:
                fits.append(r.fitness)
                rmses.append(r.inlier_rmse)
    return len(fits), float(np.mean(fits)), float(np.mean(rmses))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--distance", type=float, default=0.03)
    args = ap.parse_args(argv)
    print("| run | poses | ATE RMSE | pairs | fitness | inlier RMSE |")
    print("|---|---|---:|---:|---:|---:|")
    for run_dir in args.runs:
        run = RunFolder(run_dir)
        seq = Sequence(Path(run.read_manifest().sequence))
        gt = seq.gt_trajectory()
        assert gt is not None, f"{run_dir}'s sequence has no ground truth"
        frames = np.load(run.file("keyframes.npz"))["frame_ids"]
        clouds = {int(i): depth_cloud(seq, int(i)) for i in frames}
        for name in (RunFolder.BEFORE_REFINEMENT, "poses.tum"):
            traj = read_tum(run.file(name))
            pairs, fitness, rmse = agreement(clouds, frames, traj.poses, args.distance)
            print(f"| {run_dir.name} | `{name}` | {ate(gt, traj).rmse * 100:.2f} cm | {pairs} | "
                  f"{fitness:.4f} | {rmse * 1000:.2f} mm |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
