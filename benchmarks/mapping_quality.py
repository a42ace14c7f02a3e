"""Mapping quality with ground-truth poses (issue 3 targets), printed as a table.

1. A synthetic ground-vehicle sequence from the generator (noise-free, 200 frames by default):
   `slam map` with GT poses, `slam mesh`, then the evaluation of DESIGN.md section 7
   (frustum + occlusion culling). Targets: accuracy and completion < 1.5 cm, ratio > 97 %.
2. ../shared/data/tum_fr1_xyz_37 with GT poses (TUM preset): depth rendered from the field at
   every training pose against the input depth. Target: L1 < 2 cm. Reported twice: with
   depth-guided samples (as during training and in Co-SLAM's evaluation) and with 256 uniform
   samples only (no knowledge of the measured depth).

    python -m benchmarks.mapping_quality [--frames 200] [--size 640x480] [--scene warehouse]
        [--preset synthetic] [--tum-preset tum] [--out bench-out/mapping] [--skip-tum]
        [--skip-synthetic] [--tum-stride 4]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import torch

from benchmarks.common import BENCH_OUT, DATA, prepared_sequence
from slamcore.checkpoint import RunFolder
from slamcore.config import EvalConfig, build_config
from slamcore.config.sections import OWN_PROTOCOL
from slamcore.render.renderer import render_image
from slamcore.workflows.evaluate.evaluate import evaluate_run
from slamcore.workflows.mesh import load_field, mesh_run
from slamcore.workflows.run.slam import SlamJob, run_job


def synthetic_mapping(args: argparse.Namespace, out: Path) -> dict[str, float]:
    seq = prepared_sequence("synthetic", args.frames, args.size, noise=False, scene=args.scene)
    run = out / f"map-{args.scene}-{args.frames}-{args.preset}"
    start = time.perf_counter()
    summary = run_job(SlamJob(seq, run, build_config(args.preset), "map"))
    mesh_run(run)
    figures: dict[str, float] = {"frames": summary.frames, "map_s": summary.duration_s}
    for protocol in args.protocols.split(","):
        views = args.views if protocol == OWN_PROTOCOL else EvalConfig().n_views  # coslam: 1000
        cfg = dataclasses.replace(EvalConfig(), n_views=views, protocol=protocol)  # type: ignore[arg-type]
        head = evaluate_run(run, cfg, metrics_path=run / f"metrics-{protocol}.json"
                            ).metrics.headline()
        depth = head.depth_l1_m if head.depth_l1_m is not None else float("nan")
        figures |= {f"{protocol}_acc_cm": 100 * head.accuracy_m,
                    f"{protocol}_comp_cm": 100 * head.completion_m,
                    f"{protocol}_ratio_pct": head.completion_ratio,
                    f"{protocol}_depth_l1_cm": 100 * depth}
    return figures | {"total_s": time.perf_counter() - start}


def training_depth_l1(run: Path, uniform: int | None, stride: int) -> float:
    """Mean |rendered - input| depth (metres) over the valid pixels of every training frame
    (every `stride`-th pixel in both directions: a regular subsample)."""
    field, seq = load_field(RunFolder(run), torch.device("cpu"))
    cfg = RunFolder(run).read_manifest().slam_config()
    render = cfg.render if uniform is None else dataclasses.replace(
        cfg.render, n_uniform=uniform, n_surface=1, surface_range=1e-3)
    gt = seq.gt_poses
    if gt is None:
        raise SystemExit(f"{seq.path} has no ground-truth poses to render the training views from")
    total, count = 0.0, 0
    for i in range(len(seq)):
        frame = seq.frame(i)
        depth = torch.from_numpy(frame.depth)
        sub = depth[::stride, ::stride]
        pose = torch.from_numpy(gt[i]).float()
        guide = depth if uniform is None else None
        img = render_image(field, seq.intrinsics, pose, render, cfg.field.truncation, guide,
                           stride=stride)
        valid = sub > 0
        total += float((img.depth[valid] - sub[valid]).abs().sum())
        count += int(valid.sum())
    return total / max(count, 1)


def tum_depth(args: argparse.Namespace, out: Path) -> dict[str, float]:
    if not (DATA / "tum_fr1_xyz_37").is_dir():
        return {}
    seq = prepared_sequence("tum_fr1_xyz_37")
    run = out / f"map-tum-xyz-{args.tum_preset}"
    summary = run_job(SlamJob(seq, run, build_config(args.tum_preset), "map"))
    return {"frames": summary.frames, "map_s": summary.duration_s,
            "pixel_stride": args.tum_stride,
            "depth_l1_guided_cm": 100 * training_depth_l1(run, None, args.tum_stride),
            "depth_l1_uniform256_cm": 100 * training_depth_l1(run, 256, args.tum_stride)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--scene", default="warehouse")
    parser.add_argument("--preset", default="synthetic")
    parser.add_argument("--tum-preset", default="tum")
    parser.add_argument("--views", type=int, default=200,
                        help="depth-L1 virtual views of the own protocol (coslam: its 1000)")
    parser.add_argument("--protocols", default="own",
                        help="evaluation protocols of the map, comma-separated: own,coslam")
    parser.add_argument("--out", type=Path, default=BENCH_OUT / "mapping")
    parser.add_argument("--skip-tum", action="store_true")
    parser.add_argument("--tum-stride", type=int, default=4,
                        help="depth L1 on every N-th pixel in both directions (1: all; 4 "
                             "renders 1/16 of the pixels, ~4 min on 2 cores)")
    parser.add_argument("--skip-synthetic", action="store_true")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    if not args.skip_synthetic:
        syn = synthetic_mapping(args, args.out)
        print(f"synthetic {args.scene} {args.frames} frames {args.size}, preset {args.preset}, "
              "GT poses (targets: acc, comp < 1.5 cm; ratio > 97 %):")
        for key, value in syn.items():
            print(f"  {key:>24}: {value:.3f}")
    if not args.skip_tum:
        tum = tum_depth(args, args.out)
        print(f"tum_fr1_xyz_37, preset {args.tum_preset}, GT poses (target: depth L1 < 2 cm):")
        for key, value in tum.items():
            print(f"  {key:>24}: {value:.3f}")


if __name__ == "__main__":
    main()
