"""Issue 13's tracking levers, each alone and combined, beside Open3D's frame-to-frame RGB-D
odometry on the same frames, in one process (so the fps ratios share the machine's load):

    python -m benchmarks.levers --case xyz --base realtime
    python -m benchmarks.levers --case rpy --base realtime --lever odometry --lever loops
    python -m benchmarks.levers --case synthetic --frames 100 --base synthetic
    python -m benchmarks.levers --sequence PREPARED_DIR --base realtime   (any prepared folder,
        e.g. Replica office0 rendered along its real path by `slam prepare MESH --trajectory`)

Levers (config overrides on the case's preset; `--base realtime` is `slam run --realtime
--offline`, i.e. the realtime preset suited to the sequence):
odometry (the guess kept), sdf (frame-to-model SDF alignment), sdf+render, render (Co-SLAM's
rendered-ray iterations), loops (keyframe pose graph with loop closure), ba (keyframe poses
refined in the mapping steps), ba+cur (and the current frame's pose: Co-SLAM's optim_cur),
nosmooth (the realtime presets' trajectory smoother off). The `open3d+smooth` row is the
peer's trajectory through the same smoother as the base preset's (slam/smoothing.py).
Prints one table: ATE RMSE (rigid alignment, evo_ape -a) in cm, frames/s of the frame loop.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from benchmarks import speed
from benchmarks.common import cm, prepared_sequence, text_table
from benchmarks.tracking_quality import CASES
from slamcore.config import SmoothingConfig, build_config
from slamcore.data.sequence import Sequence
from slamcore.eval.trajectory import ate
from slamcore.formats.trajectory import read_tum
from slamcore.slam.smoothing import smooth_trajectory
from slamcore.workflows.run.inputs import dataset_preset, suggest_realtime_preset

LEVERS: dict[str, list[str]] = {
    "preset": [],
    "odometry": ["tracking.method=odometry"],
    "render": ["tracking.method=render", "tracking.iterations=10"],
    "sdf": ["tracking.method=sdf"],
    "sdf+render": ["tracking.method=sdf+render", "tracking.iterations=10"],
    "loops": ["loops.enabled=true"],
    "sdf+loops": ["tracking.method=sdf", "loops.enabled=true"],
    "ba": ["mapping.pose_update_every=1"],
    "ba+cur": ["mapping.pose_update_every=1", "mapping.optimise_current=true"],
    "cur": ["mapping.optimise_current=true"],
    "nosmooth": ["smoothing.enabled=false"],
}

COLUMNS = [("lever", 15), ("frames", 7), ("ATE cm", 9), ("fps", 8), ("lost", 6),
           ("vs o3d", 8), ("fps/o3d", 9)]


def smoothed_ate(seq: Path, poses: Path, cfg: SmoothingConfig) -> float | None:
    """ATE RMSE (m) of the trajectory in `poses` after the smoother `cfg` (enabled or not)."""
    gt, traj = Sequence(seq).gt_trajectory(), read_tum(poses)
    if gt is None:
        return None
    return ate(gt, smooth_trajectory(traj, cfg)).rmse


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    where = ap.add_mutually_exclusive_group(required=True)
    where.add_argument("--case", choices=list(CASES))
    where.add_argument("--sequence", type=Path, help="a prepared sequence folder instead")
    ap.add_argument("--base", default="case", help="case (its preset) | realtime | a preset")
    ap.add_argument("--lever", action="append", choices=list(LEVERS), default=[])
    ap.add_argument("--frames", type=int, default=None)
    ap.add_argument("--size", default=None, help="working size WxH (default native)")
    ap.add_argument("--set", dest="sets", action="append", default=[])
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="slam-levers-"))
    if args.sequence is not None:
        seq, preset, name = args.sequence, dataset_preset(args.sequence), args.sequence.name
        frames = len(Sequence(seq))
    else:
        source, preset, _, default_frames = CASES[args.case]
        frames, name = args.frames or default_frames, args.case
        size = args.size or ("640x480" if source == "synthetic" else None)
        seq = prepared_sequence(source, frames, size, noise=True)
    cfg_eval = speed.eval_config(0, "none")
    extra = speed.REALTIME if args.base == "realtime" else []
    base = {"case": preset, "realtime": suggest_realtime_preset(seq)}.get(args.base, args.base)
    peer = speed.run_peer(seq, out / "runs", cfg_eval, 5.0, mesh=False)
    cells = [["open3d", str(peer.frames), cm(peer.metrics.ate_rmse_m),
              f"{peer.fps:.2f}", "0", "1.00", "1.00"]]
    smoothing = build_config(base, overrides=extra + args.sets).smoothing
    peer_smooth = smoothed_ate(seq, out / "runs" / "open3d" / "poses.tum", smoothing)
    cells.append(["open3d+smooth", str(peer.frames), cm(peer_smooth), f"{peer.fps:.2f}",
                  "0", "-", "1.00"])
    for lever in args.lever or ["preset", "sdf", "loops", "sdf+loops"]:
        cfg = build_config(base, overrides=extra + LEVERS[lever] + args.sets)
        r = speed.run_neural(lever, seq, cfg, out / "runs", cfg_eval, mesh=False)
        ate, ref = r.metrics.ate_rmse_m, peer.metrics.ate_rmse_m
        cells.append([lever, str(r.frames), cm(ate), f"{r.fps:.2f}", str(r.lost),
                      f"{ate / ref:.2f}" if ate and ref else "-", f"{r.fps / peer.fps:.2f}"])
        print(text_table(COLUMNS, cells[-1:]), flush=True)
    print()
    print(f"case {name} ({frames} frames), base {base} {' '.join(extra)}")
    print(text_table(COLUMNS, cells))
    print(f"outputs in {out}; the machine is shared: fps figures are pessimistic")
    return 0


if __name__ == "__main__":
    sys.exit(main())
