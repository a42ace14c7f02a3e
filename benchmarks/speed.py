"""Speed against quality, in one process and on the same frames (issue 6):

  (a) `slam run` at the Co-SLAM budget (the sequence's dataset preset: `tum` or `synthetic`),
  (b) `slam run --realtime --offline` (the `realtime` preset: as fast as it can, no drops),
  (c) Open3D's classical pipeline: frame-to-frame RGB-D odometry + TSDF (benchmarks.classical).

Prints frames per second (the frame loop's own timing, timing.json's `fps`: frame loading
and the first frame's mapping included; "fps>0" leaves the first frame out,
`fps_after_first`), ATE RMSE against ground truth, mesh
metrics when the sequence has a ground-truth mesh (accuracy, completion, ratio, depth L1),
the ratios (b)/(c) and (b)/(a) of fps, and the device.

    python -m benchmarks.speed                         # TUM fr1/rpy, 320x240, first 40 frames
    python -m benchmarks.speed --sequence synthetic    # generator's warehouse with --noise
    python -m benchmarks.speed --frames 150            # the whole TUM sequence (slow: see below)
    python -m benchmarks.speed --skip coslam           # only (b) and (c)
    python -m benchmarks.speed --sequence MESH.ply --trajectory traj.txt --size 320x181
                                                       # a sequence rendered from a mesh

The Co-SLAM budget is slow on a CPU (about 1 s per frame plus 1000 first-frame iterations
for TUM on 2 cores), so `--frames` cuts the sequence for all three methods; the default (40)
keeps the whole benchmark within about 10-15 minutes on 2 idle cores. Sequences are prepared
once into bench-out/sequences/ (benchmarks.common.prepared_sequence); runs go to OUT (default:
a temporary folder).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import get_args

import torch

from benchmarks import classical
from benchmarks.common import cm, prepared_sequence, text_table
from slamcore.config import EvalConfig, SlamConfig, build_config
from slamcore.config.sections import CullMode
from slamcore.data.sequence import Sequence
from slamcore.eval.report import Headline
from slamcore.utils.runtime import device_name
from slamcore.workflows.evaluate.evaluate import evaluate_files
from slamcore.workflows.evaluate.inputs import read_sequence_info, run_cameras
from slamcore.workflows.mesh import mesh_run
from slamcore.workflows.run.inputs import dataset_preset, suggest_realtime_preset
from slamcore.workflows.run.slam import SlamJob, run_job

REALTIME = ["realtime.enabled=true", "realtime.offline=true"]
#: (a) is Co-SLAM's budget, which stops with the last mapping step (no final refinement).
COSLAM = ["mapping.final_iterations=0"]


@dataclass(frozen=True)
class MethodResult:
    """One method's figures. Convention: metres, seconds, percent (completion ratio)."""

    name: str
    frames: int
    fps: float
    fps_after_first: float
    duration_s: float
    metrics: Headline
    lost: int = 0
    dropped: int = 0
    device: str = ""
    note: str = ""


# ---------------------------------------------------------------- evaluation


def eval_config(views: int, cull: CullMode) -> EvalConfig:
    return EvalConfig(n_views=views, cull=cull)


def evaluate_outputs(seq_dir: Path, traj: Path, mesh: Path | None, cfg: EvalConfig,
                     out_dir: Path) -> Headline:
    """ATE (and mesh metrics when `mesh` and the sequence's GT mesh exist) of output files."""
    info = read_sequence_info(seq_dir)
    gt_mesh = info.gt_mesh if mesh is not None else None
    cams = run_cameras(info, traj, cfg) if gt_mesh is not None else None
    report = evaluate_files(mesh if gt_mesh is not None else None, gt_mesh,
                            traj if info.gt_traj is not None else None, info.gt_traj, cfg,
                            out_dir, cameras=cams)
    return report.metrics.headline()


# ---------------------------------------------------------------- methods


def run_neural(name: str, seq_dir: Path, cfg: SlamConfig, out_dir: Path, cfg_eval: EvalConfig,
               mesh: bool = True, mesh_voxel: float | None = None) -> MethodResult:
    """`slam run` (then `slam mesh` at `mesh_voxel` metres when the sequence has a GT mesh and
    `mesh`), evaluated."""
    run_dir = out_dir / name
    summary = run_job(SlamJob(seq_dir, run_dir, cfg, "slam"))
    mesh_path = None
    notes = [f"final refinement {summary.refine_s:.1f} s"] if summary.refine_s > 0 else []
    if mesh and read_sequence_info(seq_dir).gt_mesh is not None:
        t0 = time.perf_counter()
        mesh_path = mesh_run(run_dir, voxel=mesh_voxel).path
        notes.append(f"mesh {time.perf_counter() - t0:.1f} s")
    note = ", ".join(notes)
    metrics = evaluate_outputs(seq_dir, run_dir / "poses.tum", mesh_path, cfg_eval, run_dir)
    return MethodResult(name, summary.frames, summary.fps, summary.fps_after_first,
                        summary.duration_s, metrics, summary.lost, summary.dropped,
                        summary.device, note)


def run_peer(seq_dir: Path, out_dir: Path, cfg_eval: EvalConfig, tsdf_depth_max: float,
             mesh: bool = True, name: str = "open3d") -> MethodResult:
    """Open3D odometry + TSDF on the same prepared frames, evaluated like the runs."""
    opts = classical.ClassicalOptions(tsdf=mesh, tsdf_depth_max=tsdf_depth_max)
    result = classical.run_classical(Sequence(seq_dir), opts)
    written = classical.write_outputs(result, out_dir / name)
    mesh_path = next((p for p in written if p.suffix == ".ply"), None)
    metrics = evaluate_outputs(seq_dir, out_dir / name / "poses.tum", mesh_path, cfg_eval,
                               out_dir / name)
    after = (result.frames - 1) / max(result.duration_s - result.first_s, 1e-9)
    note = (f"{1000 * result.odometry_s / result.frames:.0f} ms odometry + "
            f"{1000 * result.integration_s / result.frames:.0f} ms TSDF per frame, "
            f"{result.failures} odometry failures")
    return MethodResult(name, result.frames, result.fps, after, result.duration_s, metrics,
                        device=f"{device_name(torch.device('cpu'))}, open3d", note=note)


# ---------------------------------------------------------------- report


COLUMNS = [("method", 12), ("frames", 7), ("fps", 8), ("fps>0", 8), ("time s", 9),
           ("ATE cm", 9), ("acc cm", 9), ("comp cm", 9), ("ratio %", 9), ("dL1 cm", 9),
           ("lost", 6), ("drop", 6)]


def table(rows: list[MethodResult]) -> str:
    """One row per method."""
    cells = []
    for r in rows:
        m = r.metrics
        ratio = "-" if m.completion_ratio is None else f"{m.completion_ratio:.1f}"
        cells.append([r.name, str(r.frames), f"{r.fps:.2f}", f"{r.fps_after_first:.2f}",
                      f"{r.duration_s:.1f}", cm(m.ate_rmse_m), cm(m.accuracy_m),
                      cm(m.completion_m), ratio, cm(m.depth_l1_m), str(r.lost),
                      str(r.dropped)])
    return text_table(COLUMNS, cells)


def ratios(rows: dict[str, MethodResult]) -> list[str]:
    out = []
    rt = rows.get("realtime")
    for other, label in (("open3d", "(b)/(c)"), ("coslam", "(b)/(a)")):
        if rt is not None and other in rows:
            out.append(f"fps {label} realtime/{other}: {rt.fps / rows[other].fps:.2f} "
                       f"(after the first frame {rt.fps_after_first / rows[other].fps_after_first:.2f})")
            a, b = rt.metrics.ate_rmse_m, rows[other].metrics.ate_rmse_m
            if a is not None and b:
                out.append(f"ATE {label} realtime/{other}: {a / b:.2f}")
    return out


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sequence", default="tum",
                    help="tum (fr1/rpy), synthetic, a ../shared/data folder or a dataset path")
    ap.add_argument("--frames", type=int, default=40,
                    help="first N frames for all methods (default 40: ~10-15 min on 2 cores)")
    ap.add_argument("--size", default="320x240", help="working resolution WxH")
    ap.add_argument("--scene", default="warehouse", help="synthetic scene")
    ap.add_argument("--no-noise", action="store_true", help="synthetic without sensor noise")
    ap.add_argument("--trajectory", type=Path, default=None,
                    help="camera path when --sequence is a mesh (rendered, as `slam prepare "
                         "MESH --trajectory FILE`)")
    ap.add_argument("--out", type=Path, default=None, help="folder for the runs")
    ap.add_argument("--coslam-preset", default=None, help="(a)'s preset (default: from data)")
    ap.add_argument("--realtime-preset", default=None,
                    help="(b)'s preset (default: realtime-<dataset> when there is one, else "
                         "realtime, as `slam run --realtime` picks)")
    ap.add_argument("--set", dest="sets", action="append", default=[],
                    help="override for (b), e.g. --set tracking.frontend=open3d")
    ap.add_argument("--coslam-set", action="append", default=[], help="override for (a)")
    ap.add_argument("--skip", action="append", default=[], choices=["coslam", "realtime", "open3d"])
    ap.add_argument("--views", type=int, default=100, help="depth L1 views (Co-SLAM: 1000)")
    ap.add_argument("--cull", default="occlusion", choices=get_args(CullMode), help="mesh culling")
    ap.add_argument("--no-mesh", action="store_true", help="skip meshes and mesh metrics")
    ap.add_argument("--mesh-voxel", type=float, default=0.04,
                    help="marching-cubes voxel of the neural meshes (m; DESIGN: 0.02, ~2 min "
                         "each for the synthetic warehouse on 2 cores)")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="slam-speed-"))
    tag = f"{Path(args.sequence).name}_{args.frames}_{args.size}"
    seq_dir = prepared_sequence(args.sequence, args.frames, args.size, noise=not args.no_noise,
                                scene=args.scene, trajectory=args.trajectory)
    seq = Sequence(seq_dir)
    rt_preset = args.realtime_preset or suggest_realtime_preset(seq_dir)
    coslam_cfg = build_config(args.coslam_preset or dataset_preset(seq_dir),
                              overrides=COSLAM + args.coslam_set)
    print(f"sequence {seq_dir} ({seq.name}): {len(seq)} frames at "
          f"{seq.intrinsics.width}x{seq.intrinsics.height}; (a) preset {coslam_cfg.preset}, "
          f"(b) preset {rt_preset} --realtime --offline {' '.join(args.sets)}; "
          f"torch threads {torch.get_num_threads()}; neural meshes at {args.mesh_voxel} m, "
          f"Open3D TSDF at 0.02 m; depth L1 over {args.views} views, {args.cull} culling",
          flush=True)
    cfg_eval = eval_config(args.views, args.cull)
    runs = out / "runs" / tag
    rows: dict[str, MethodResult] = {}
    if "open3d" not in args.skip:
        rows["open3d"] = run_peer(seq_dir, runs, cfg_eval, coslam_cfg.render.far,
                                  not args.no_mesh)
        print(table([rows["open3d"]]), flush=True)
    if "realtime" not in args.skip:
        cfg = build_config(rt_preset, overrides=REALTIME + args.sets)
        rows["realtime"] = run_neural("realtime", seq_dir, cfg, runs, cfg_eval, not args.no_mesh,
                                      args.mesh_voxel)
        print(table([rows["realtime"]]), flush=True)
    if "coslam" not in args.skip:
        rows["coslam"] = run_neural("coslam", seq_dir, coslam_cfg, runs, cfg_eval,
                                    not args.no_mesh, args.mesh_voxel)
    print()
    print(table([rows[k] for k in ("coslam", "realtime", "open3d") if k in rows]))
    for r in rows.values():
        print(f"{r.name}: {r.device}{'; ' + r.note if r.note else ''}")
    for line in ratios(rows):
        print(line)
    print(f"outputs in {runs}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
