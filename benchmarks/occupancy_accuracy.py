"""Cell accuracy of `slam export --occupancy` on a synthetic world against the generator's
true layout (data/synthetic/footprint.py): occupied/free agreement over the cells the map
calls known, at 5 cm cells, for each run folder given (its mesh.ply and poses.tum); and, as
a reference without a reconstruction, the sequence's depth back-projected with GT poses.

    nice -n 10 python -m benchmarks.occupancy_accuracy RUN [RUN ...] [--scene warehouse]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from slamcore.checkpoint import RunFolder
from slamcore.data.sequence import Sequence
from slamcore.data.synthetic.footprint import footprints
from slamcore.formats.ply import read_ply
from slamcore.formats.trajectory import read_tum
from slamcore.occupancy.grid import (
    GridOptions,
    OccupancyGrid,
    cell_accuracy,
    occupancy_grid,
    rasterise_footprints,
)
from slamcore.occupancy.ground import fit_ground
from slamcore.workflows.export import ExportOptions, compute_grid


def _report(name: str, grid: OccupancyGrid, scene: str, seed: int, opts: GridOptions) -> None:
    truth = rasterise_footprints(footprints(scene, seed, opts.band), grid.frame)
    acc = cell_accuracy(grid.cells, truth)
    g = grid.ground
    print(f"{name:40s} accuracy {100 * acc.accuracy:5.1f} %  known cells {acc.known_cells:6d}  "
          f"occupied recall {100 * acc.occupied_recall:5.1f} %  free recall "
          f"{100 * acc.free_recall:5.1f} %  ground {g.source}, offset {g.offset:+.3f} m")


def _gt_poses(seq: Sequence) -> np.ndarray:
    gt = seq.gt_poses
    if gt is None:
        raise SystemExit(f"{seq.path} has no ground-truth poses")
    return gt


def _depth_points(seq: Sequence, gt: np.ndarray) -> np.ndarray:
    k = seq.meta.intrinsics
    v, u = np.mgrid[0:k.height:2, 0:k.width:2]
    out = []
    for i in range(len(seq)):
        d = seq.frame(i).depth[v, u]
        m = d > 0
        cam = np.stack([(u[m] - k.cx) / k.fx * d[m], (v[m] - k.cy) / k.fy * d[m], d[m]], 1)
        out.append(cam @ gt[i, :3, :3].T + gt[i, :3, 3])
    return np.concatenate(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--scene", default="warehouse")
    ap.add_argument("--seed", type=int, default=0, help="the generator seed of the sequence")
    args = ap.parse_args()
    opts = GridOptions()
    first = RunFolder(args.runs[0]).read_manifest()
    seq = Sequence(Path(first.sequence))
    gt = _gt_poses(seq)
    pts = _depth_points(seq, gt)
    grid = occupancy_grid(pts, gt, fit_ground(pts, gt, 1e-3), opts)
    _report("depth + GT poses (no reconstruction)", grid, args.scene, args.seed, opts)
    for run_dir in args.runs:
        run = RunFolder(run_dir)
        grid = compute_grid(read_ply(run.mesh_path), read_tum(run.poses_path).poses,
                            ExportOptions(grid=opts))
        _report(str(run_dir), grid, args.scene, args.seed, opts)


if __name__ == "__main__":
    main()
