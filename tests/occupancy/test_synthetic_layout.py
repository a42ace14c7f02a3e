"""The occupancy grid of the bundled warehouse drive (its depth frames back-projected with
the ground-truth poses) against the generator's true layout."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from slamcore.data.sequence import Sequence
from slamcore.data.synthetic.footprint import footprints
from slamcore.occupancy.grid import (
    FREE,
    GridOptions,
    cell_accuracy,
    occupancy_grid,
    rasterise_footprints,
)
from slamcore.occupancy.ground import fit_ground
from tests.present import present

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"


def _points(seq: Sequence, stride: int = 2) -> tuple[np.ndarray, float]:
    """World points of every other frame's depth, every `stride`-th pixel, and a rough area
    per point (for the floor-size check)."""
    k = seq.meta.intrinsics
    v, u = np.mgrid[0:k.height:stride, 0:k.width:stride]
    out = []
    for i in range(0, len(seq), 2):
        f = seq.frame(i)
        d = f.depth[v, u]
        m = d > 0
        cam = np.stack([(u[m] - k.cx) / k.fx * d[m], (v[m] - k.cy) / k.fy * d[m], d[m]], 1)
        pose = present(f.gt_pose)
        out.append(cam @ pose[:3, :3].T + pose[:3, 3])
    return np.concatenate(out), 1e-3


def test_warehouse_grid_matches_the_true_layout() -> None:
    seq = Sequence(SAMPLE)
    points, area = _points(seq)
    ground = fit_ground(points, present(seq.gt_poses), area)
    assert abs(ground.offset) < 0.01 and ground.up[2] > 0.9999  # floor top at z = 0
    opts = GridOptions()
    grid = occupancy_grid(points, present(seq.gt_poses), ground, opts)
    truth = rasterise_footprints(footprints("warehouse", 0, opts.band), grid.frame)
    acc = cell_accuracy(grid.cells, truth)
    assert acc.known_cells > 5000
    assert acc.accuracy > 0.94, acc  # docs/results/vehicles.md "Ground vehicles: measured (issue 14)": the full pipeline
    assert acc.occupied_recall > 0.9 and acc.free_recall > 0.9
    # the floor 2 m ahead of each camera (nearer is below the view) is free
    gt = present(seq.gt_poses)
    ahead = gt[:, :3, 3] + gt[:, :3, 2] * [2, 2, 0]
    idx, inside = grid.frame.cells(grid.frame.to_map(ahead))
    assert inside.all() and (grid.cells.ravel()[idx] == FREE).all()
