"""Does the fast evaluation give the figures the slow one gives? The own protocol's two
shortcuts against their references, on a run folder and on the Replica office0 stand-in:

- occlusion culling by the mesh's depth at the four pixel centres around each vertex (a ray
  of its own only for the vertices those leave undecided) against a ray to every candidate
  vertex (`ray_per_vertex=True`): faces whose kept/dropped verdict differs, CPU seconds,
  and accuracy / completion / ratio from both culls for several seeds (the seed spread is
  the yardstick for the difference);
- Depth L1 at one ray per 4 x 4 pixels (`eval.depth_stride` 4) against every pixel, on the
  same culled meshes and views.

Cases: RUN (a run folder with mesh.ply whose sequence has gt_mesh.ply, e.g. the demo's);
`--replica`: ../shared/data/replica_office0_4frames' office0 mesh as GT, the perturbed copy of
benchmarks.eval_speed as the reconstruction, 200 of its 2000 cameras (1200x680).
CPU seconds are the process' (all threads).

    python -m benchmarks.eval_agreement [RUN] [--replica] [--seeds 3] [--views 1000]
    python -m benchmarks.eval_agreement RUN --seeds 0     # the culling table alone
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

from benchmarks.eval_speed import OFFICE0_INTRINSICS, REPLICA, perturbed
from slamcore.config import EvalConfig
from slamcore.eval.depth import depth_l1
from slamcore.eval.reconstruction import reconstruction_metrics
from slamcore.formats.ply import read_ply
from slamcore.formats.trajectory import read_matrix_rows
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.cull import in_some_frustum, subsample_cameras, visible_vertices
from slamcore.mesh.faces import keep_faces, subdivide
from slamcore.workflows.evaluate.inputs import read_sequence_info, run_cameras, sequence_of

T = TypeVar("T")


def cpu(f: Callable[..., T], *args: object, **kwargs: object) -> tuple[T, float]:
    """f(*args, **kwargs) and the CPU seconds it took."""
    c0 = time.process_time()
    return f(*args, **kwargs), time.process_time() - c0


def cull_both_ways(name: str, mesh: TriangleMesh, poses: np.ndarray, intr: Intrinsics,
                   cfg: EvalConfig) -> tuple[TriangleMesh, TriangleMesh]:
    """(reference-culled, fast-culled) `mesh`, after the protocol's subdivision; prints a
    table row."""
    whole = mesh
    if cfg.cull_max_edge > 0:
        cams = poses[subsample_cameras(len(poses), cfg.cull_max_cameras)]
        mesh = subdivide(mesh, cfg.cull_max_edge, in_some_frustum(cams, intr, cfg.cull_max_depth))
    out = []
    for reference in (True, False):
        seen, s = cpu(visible_vertices, mesh, poses, intr, "occlusion", None,
                      cfg.cull_max_depth, cfg.cull_tolerance, cfg.cull_max_cameras,
                      ray_per_vertex=reference, occluder=whole)
        out.append((np.asarray(seen[mesh.faces].any(axis=1), dtype=bool), s))
    (ref, ref_s), (fast, fast_s) = out
    print(f"| {name} | {len(mesh.faces):,} | {100 * ref.mean():.2f} % | "
          f"{100 * (ref != fast).mean():.3f} % ({(ref & ~fast).sum()} dropped, "
          f"{(fast & ~ref).sum()} added) | {ref_s:.1f} | {fast_s:.1f} |", flush=True)
    return keep_faces(mesh, ref), keep_faces(mesh, fast)


def compare_case(label: str, rec: TriangleMesh, gt: TriangleMesh, poses: np.ndarray,
                 intr: Intrinsics, seeds: int, views: int) -> None:
    """Print the culling, mesh-metric and Depth L1 tables (no metric tables for 0 seeds)."""
    cfg = EvalConfig()
    print(f"\n### {label}\n\n| mesh | faces (split, in view) | kept (reference) | faces "
          "differing | reference CPU s | as culling does CPU s |\n|---|---:|---:|---:|---:|---:|")
    rec_ref, rec_fast = cull_both_ways("reconstruction", rec, poses, intr, cfg)
    gt_ref, gt_fast = cull_both_ways("ground truth", gt, poses, intr, cfg)
    if not seeds:
        return
    print("\n| seed | acc ref / fast [cm] | comp ref / fast [cm] | ratio ref / fast [%] |\n"
          "|---:|---:|---:|---:|")
    for seed in range(seeds):
        a, b = (reconstruction_metrics(r, g, cfg.samples, cfg.completion_threshold,
                                       cfg.fscore_threshold, seed)
                for r, g in ((rec_ref, gt_ref), (rec_fast, gt_fast)))
        print(f"| {seed} | {100 * a.accuracy_m:.3f} / {100 * b.accuracy_m:.3f} | "
              f"{100 * a.completion_m:.3f} / {100 * b.completion_m:.3f} | "
              f"{a.completion_ratio:.2f} / {b.completion_ratio:.2f} |", flush=True)
    print(f"\n| seed | Depth L1 every pixel [cm] | 1 ray per 4x4 [cm] | difference | "
          f"CPU s every pixel / strided |   ({views} views, fast-culled meshes)\n"
          "|---:|---:|---:|---:|---:|")
    for seed in range(seeds):
        args = (rec_fast, gt_fast, views, cfg.view_size, cfg.view_focal, seed,
                cfg.min_valid_fraction)
        full, full_s = cpu(depth_l1, *args)
        fast, fast_s = cpu(depth_l1, *args, stride=cfg.depth_stride)
        rel = 100 * (fast.depth_l1_m - full.depth_l1_m) / full.depth_l1_m
        print(f"| {seed} | {100 * full.depth_l1_m:.4f} | {100 * fast.depth_l1_m:.4f} | "
              f"{rel:+.2f} % | {full_s:.1f} / {fast_s:.1f} |", flush=True)


def run_case(run: Path, seeds: int, views: int) -> None:
    seq = read_sequence_info(sequence_of(run))
    cams = run_cameras(seq, run / "poses.tum", EvalConfig())
    assert cams is not None and seq.gt_mesh is not None, f"{run}: no cameras or GT mesh"
    compare_case(f"{run} ({len(cams.poses)} cameras)", read_ply(run / "mesh.ply"),
                 read_ply(seq.gt_mesh), cams.poses, cams.intrinsics, seeds, views)


def replica_case(seeds: int, views: int) -> None:
    gt = read_ply(REPLICA / "office0_mesh.ply")
    poses = read_matrix_rows(REPLICA / "office0" / "traj.txt")
    compare_case("Replica office0 stand-in (200 of 2000 cameras)", perturbed(gt), gt, poses,
                 OFFICE0_INTRINSICS, seeds, views)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, nargs="?")
    parser.add_argument("--replica", action="store_true")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--views", type=int, default=EvalConfig().n_views)
    args = parser.parse_args()
    if args.run is not None:
        run_case(args.run, args.seeds, args.views)
    if args.replica:
        if REPLICA.is_dir():
            replica_case(args.seeds, args.views)
        else:
            print("replica: skipped, ../shared/data/replica_office0_4frames absent")


if __name__ == "__main__":
    main()
