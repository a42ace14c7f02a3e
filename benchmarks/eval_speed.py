"""How long `slam eval` takes, per phase, under both protocols (issues 11 section 3 and 17).

Cases:
- replica: Co-SLAM's protocol on a Replica-sized scene: ../shared/data/replica_office0_4frames'
  office0 mesh as ground truth, a perturbed copy of it (1 cm shift, 3 mm vertex noise, a
  region deleted) as the reconstruction, culling with all 2000 office0 poses (1200x680,
  f 600); 1000 depth views, 200k samples. Run twice: the second reuses the saved views.
- sample: the bundled 40-frame sample: its GT mesh perturbed the same way, evaluated as
  `slam eval MESH --gt GT` (no cameras) and with the sequence's 40 cameras (as `slam eval
  RUN`), under the default (own) protocol and under coslam.

Prints one table row per (case, protocol) with "wall / CPU" seconds of the whole evaluation
and of each phase (CPU: the process' CPU time over all threads, which load from other work
does not inflate; on an idle 2-core machine the wall time is about CPU / 2 for the parallel
phases). The machine is shared: wall-clock figures are pessimistic.

    nice -n 10 python -m benchmarks.eval_speed [--cases replica,sample] [--views N]
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import DATA, SAMPLE
from slamcore.config import EvalConfig
from slamcore.formats.ply import read_ply, write_ply
from slamcore.formats.trajectory import Trajectory, read_matrix_rows, write_tum
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.utils.runtime import Timer
from slamcore.workflows.evaluate.evaluate import evaluate_files
from slamcore.workflows.evaluate.inputs import CullCameras, read_sequence_info, run_cameras

REPLICA = DATA / "replica_office0_4frames"
#: Replica's camera (1200x680, f 600), as `slam prepare MESH --trajectory` renders it.
OFFICE0_INTRINSICS = Intrinsics(width=1200, height=680, fx=600.0, fy=600.0, cx=599.5, cy=339.5)
VIEWS = 1000
PHASES = ("culling", "icp", "samples_kdtree", "view_sampling", "depth_views", "error_plot")


def perturbed(mesh: TriangleMesh, seed: int = 0) -> TriangleMesh:
    """A stand-in reconstruction: shifted 1 cm in x, 3 mm Gaussian vertex noise, and the
    faces of a 1 m-wide slab through the middle deleted."""
    rng = np.random.default_rng(seed)
    verts = mesh.vertices + [0.01, 0.0, 0.0] + rng.normal(scale=0.003, size=mesh.vertices.shape)
    centre = mesh.vertices[mesh.faces].mean(axis=1)
    mid = np.median(mesh.vertices[:, 0])
    keep = np.abs(centre[:, 0] - mid) > 0.5
    return TriangleMesh(vertices=verts, faces=mesh.faces[keep], colors=mesh.colors)


def _row(case: str, protocol: str, total: tuple[float, float], timer: Timer | None,
         extra: str) -> str:
    wall, cpu = (timer.totals, timer.cpu) if timer else ({}, {})
    cells = " | ".join(f"{wall[p]:.1f} / {cpu[p]:.1f}" if p in wall else "-" for p in PHASES)
    return f"| {case} | {protocol} | {total[0]:.1f} / {total[1]:.1f} | {cells} | {extra} |"


def _run(case: str, rec: Path, gt: Path, cfg: EvalConfig, out: Path,
         cameras: CullCameras | None, hints: tuple[str, ...] = ()) -> str:
    t0, c0 = time.perf_counter(), time.process_time()
    report = evaluate_files(rec, gt, None, None, cfg, out, cameras=cameras, hints=hints,
                            label=case)
    total = (time.perf_counter() - t0, time.process_time() - c0)
    m = report.metrics
    h = m.headline()
    depth = "-" if h.depth_l1_m is None else f"{100 * h.depth_l1_m:.2f}"
    extra = (f"acc {100 * (h.accuracy_m or 0):.2f} cm, comp {100 * (h.completion_m or 0):.2f} "
             f"cm, ratio {h.completion_ratio or 0:.1f} %, depth L1 {depth} cm")
    row = _row(case, cfg.protocol, total, m.timer, extra)
    print(row, flush=True)  # as soon as it is measured
    return row


def replica_case(tmp: Path) -> list[str]:
    if not REPLICA.is_dir():
        return ["| replica | - | skipped: ../shared/data/replica_office0_4frames absent |"]
    gt_path = REPLICA / "office0_mesh.ply"
    rec_path = write_ply(tmp / "office0_perturbed.ply", perturbed(read_ply(gt_path)))
    poses = read_matrix_rows(REPLICA / "office0" / "traj.txt")
    # Co-SLAM's protocol culls a fixed ground truth with the whole trajectory, kept beside
    # its sequence: here a scratch folder stands for it (the shared data stays read-only).
    whole = write_tum(tmp / "office0" / "groundtruth.tum",
                      Trajectory(np.arange(len(poses), dtype=np.float64), poses))
    cameras = CullCameras(poses=poses, intrinsics=OFFICE0_INTRINSICS, sequence=tmp / "office0",
                          whole_traj=whole)
    cfg = dataclasses.replace(EvalConfig(), protocol="coslam", view_box="replica", n_views=VIEWS)
    out = tmp / "replica"
    rows = [_run("replica office0, 2000 cameras", rec_path, gt_path, cfg, out, cameras)]
    rows.append(_run("same, views reused", rec_path, gt_path, cfg, out, cameras))
    return rows


def sample_case(tmp: Path) -> list[str]:
    gt_path = SAMPLE / "gt_mesh.ply"
    rec_path = write_ply(tmp / "sample_perturbed.ply", perturbed(read_ply(gt_path)))
    info = read_sequence_info(SAMPLE)
    assert info.intrinsics is not None and info.gt_traj is not None
    cameras = run_cameras(info, None, EvalConfig())  # the sequence's, as `slam eval RUN`
    rows = []
    for protocol in ("own", "coslam"):
        cfg = dataclasses.replace(EvalConfig(), protocol=protocol, n_views=VIEWS)
        rows.append(_run("sample, MESH --gt GT", rec_path, gt_path, cfg,
                         tmp / f"bare-{protocol}", None))
        rows.append(_run("sample, 40 cameras", rec_path, gt_path, cfg, tmp / f"cams-{protocol}",
                         cameras, (info.source,)))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="replica,sample")
    parser.add_argument("--views", type=int, default=1000,
                        help="depth L1 views (the protocol's 1000; fewer to fit a busy machine)")
    args = parser.parse_args()
    global VIEWS
    VIEWS = args.views
    logging.basicConfig(level=logging.WARNING)
    print("| case | protocol | total | " + " | ".join(PHASES) + " | metrics |")
    print("|---|---|---:|" + "---:|" * len(PHASES) + "---|")
    with tempfile.TemporaryDirectory() as tmp:
        for case in args.cases.split(","):
            rows = {"replica": replica_case, "sample": sample_case}[case](Path(tmp))
            for row in rows:
                if row.startswith("| replica | - |"):
                    print(row, flush=True)  # the skip line (measured rows print themselves)


if __name__ == "__main__":
    main()
