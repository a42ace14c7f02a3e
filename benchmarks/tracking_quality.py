"""Tracking quality of the full SLAM loop (issue 4), beside Open3D's frame-to-frame RGB-D
odometry (open3d.t.pipelines.odometry, point-to-plane) on the same frames:

| case      | sequence                                   | preset    | target ATE RMSE |
|-----------|--------------------------------------------|-----------|-----------------|
| synthetic | generator's ground-vehicle warehouse, --noise | synthetic | < 1 cm        |
| rpy       | ../shared/data/tum_fr1_rpy_150 (fast rotation) | tum     | < 3 cm          |
| xyz       | ../shared/data/tum_fr1_xyz_37              | tum       | < 1.5 cm        |

    python -m benchmarks.tracking_quality                      # all three, Co-SLAM budget
    python -m benchmarks.tracking_quality --only xyz --frames 10 --set mapping.first_iterations=50
    python -m benchmarks.tracking_quality --realtime           # add the realtime preset's ATE

Frames are read at their prepared size (TUM 640x480; the synthetic sequence is rendered at
--size, default 640x480). The Co-SLAM budget is slow on a CPU (TUM: 1000 first-frame
iterations, then ~2 s per frame on 2 cores); `--frames` cuts every sequence, as in
benchmarks/speed.py. Prints one table; ATE is rigid-aligned (evo_ape -a), in cm.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from benchmarks import speed
from benchmarks.common import cm, prepared_sequence, text_table
from slamcore.config import build_config
from slamcore.workflows.run.inputs import suggest_realtime_preset

CASES = {  # name: (source, preset, target ATE m, default frames)
    "synthetic": ("synthetic", "synthetic", 0.010, 100),
    "rpy": ("tum_fr1_rpy_150", "tum", 0.030, 150),
    "xyz": ("tum_fr1_xyz_37", "tum", 0.015, 37),
}


@dataclass(frozen=True)
class CaseResult:
    """One case's figures. Convention: ATE in metres (None without ground truth)."""

    name: str
    preset: str
    target_m: float
    frames: int
    ate_m: float | None
    fps: float
    lost: int
    peer_ate_m: float | None
    peer_fps: float
    realtime_ate_m: float | None = None
    realtime_fps: float | None = None
    device: str = ""


COLUMNS = [("case", 10), ("preset", 10), ("frames", 7), ("ATE cm", 9), ("target", 8),
           ("met", 5), ("open3d cm", 11), ("rt cm", 8), ("fps", 7), ("o3d fps", 9),
           ("rt fps", 8), ("lost", 6)]


def table(rows: list[CaseResult]) -> str:
    """One row per case: the SLAM run's ATE against its target, Open3D's beside it."""
    cells = []
    for r in rows:
        met = "-" if r.ate_m is None else ("yes" if r.ate_m < r.target_m else "no")
        rt_fps = "-" if r.realtime_fps is None else f"{r.realtime_fps:.2f}"
        cells.append([r.name, r.preset, str(r.frames), cm(r.ate_m),
                      f"< {100 * r.target_m:g}", met, cm(r.peer_ate_m),
                      cm(r.realtime_ate_m), f"{r.fps:.2f}", f"{r.peer_fps:.1f}", rt_fps,
                      str(r.lost)])
    return text_table(COLUMNS, cells)


def run_case(name: str, args: argparse.Namespace, out: Path) -> CaseResult:
    source, preset, target, default_frames = CASES[name]
    frames = args.frames or default_frames
    size = args.size if source == "synthetic" else args.tum_size
    seq_dir = prepared_sequence(source, frames, size, noise=True, scene=args.scene)
    runs = out / "runs" / f"{name}_{frames}_{size}"
    cfg_eval = speed.eval_config(0, "none")
    cfg = build_config(args.preset or preset, overrides=args.sets)
    neural = speed.run_neural("coslam", seq_dir, cfg, runs, cfg_eval, mesh=False)
    peer = speed.run_peer(seq_dir, runs, cfg_eval, cfg.render.far, mesh=False)
    result = CaseResult(name, cfg.preset, target, neural.frames, neural.metrics.ate_rmse_m,
                        neural.fps, neural.lost, peer.metrics.ate_rmse_m, peer.fps,
                        device=neural.device)
    if args.realtime:
        rt_cfg = build_config(suggest_realtime_preset(seq_dir),
                              overrides=speed.REALTIME + args.realtime_sets)
        rt = speed.run_neural("realtime", seq_dir, rt_cfg, runs, cfg_eval, mesh=False)
        result = dataclasses.replace(result, realtime_ate_m=rt.metrics.ate_rmse_m,
                                     realtime_fps=rt.fps)
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", action="append", choices=list(CASES), default=[])
    ap.add_argument("--frames", type=int, default=None, help="first N frames of every case")
    ap.add_argument("--size", default="640x480", help="synthetic rendering size WxH")
    ap.add_argument("--tum-size", default=None, help="TUM working size WxH (default native)")
    ap.add_argument("--scene", default="warehouse")
    ap.add_argument("--preset", default=None, help="override every case's preset")
    ap.add_argument("--set", dest="sets", action="append", default=[], help="config override")
    ap.add_argument("--realtime", action="store_true", help="also run the realtime preset")
    ap.add_argument("--realtime-set", dest="realtime_sets", action="append", default=[])
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="slam-tracking-"))
    rows = []
    for name in args.only or list(CASES):
        rows.append(run_case(name, args, out))
        print(table(rows[-1:]), flush=True)
    print()
    print(table(rows))
    print(f"device: {rows[0].device if rows else ''}; outputs in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
