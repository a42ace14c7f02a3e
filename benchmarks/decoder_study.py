"""The earlier, `realtime`-preset decoder comparison (superseded for the thesis' tables by
benchmarks/thesis_tables.py at Co-SLAM's budget): `relu` (Co-SLAM) vs `swish-selu-mish` vs
`swish-selu-mish-alt` at each variant's own width (the README's old figures ran -alt at 32
through a default --hidden 32, since removed), three seeds each, on a synthetic
ground-vehicle drive and on the real TUM fr1/rpy (../shared/data/tum_fr1_rpy_150), with `slam sweep`'s table per dataset.

Every run is `slam run` + `slam mesh` + `slam eval` in its own folder (resumable: rerun the
same command to finish an interrupted study; finished runs are skipped). Runs use one torch
thread each and `--workers` = the cores, so reruns give bit-identical numbers; frames are
processed offline (every frame, no live-rate dropping) for the same reason. TUM has no
ground-truth mesh: its rows have ATE and duration only.

Default budget (preset `realtime` on both, 60 synthetic frames at 320x240, all 150 TUM
frames, 18 runs, 100k evaluation points, 200 depth views, a 4 cm mesh instead of the
protocol's 2 cm): estimated 20-40 min on an idle 2-core machine, not run in full here. The
estimate: one thread ran 10 realtime frames (with the first frame's 100 iterations) in
~20 s on a 2-core machine at load ~5, so <1 s per frame idle; occlusion-culled evaluation
of one synthetic run took ~1.5 min at that load (TUM has no mesh to evaluate). `--tum-preset
tum` uses Co-SLAM's TUM settings instead: several times slower on a CPU (1000 first-frame
iterations, 20 per mapping step, 85 samples per ray).

    python benchmarks/decoder_study.py [--work slam-out/decoder_study] [--datasets synthetic,tum]
        [--frames N] [--preset realtime] [--tum-preset realtime] [--seeds 3] [--workers N]
        [--decoders relu,swish-selu-mish,swish-selu-mish-alt] [--hidden N,...]
        [--eval-points 100000] [--eval-views 200] [--voxel 0.04] [--noise]

A quick check that the pipeline works (a minute or two):
    python benchmarks/decoder_study.py --frames 10 --preset tiny --tum-preset tiny --seeds 1 \\
        --eval-points 2000 --eval-views 4 --voxel 0.1 --work /tmp/decoder_study_check
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from slamcore.errors import SlamError
from slamcore.utils.atomic import atomic_write_text
from slamcore.utils.runtime import available_cores
from slamcore.workflows.prepare.prepare import PrepareOptions, prepare
from slamcore.workflows.sweep.plan import SweepSpec, parse_ints, parse_names
from slamcore.workflows.sweep.sweep import SweepResult, run_sweep

ROOT = Path(__file__).resolve().parents[1]
TUM = ROOT / ".." / "shared" / "data" / "tum_fr1_rpy_150"
DECODERS = "relu,swish-selu-mish,swish-selu-mish-alt"


def _args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--work", type=Path, default=Path("slam-out/decoder_study"))
    p.add_argument("--datasets", default="synthetic,tum", help="synthetic and/or tum")
    p.add_argument("--frames", type=int, default=None,
                   help="frames per sequence (default: 60 synthetic, all 150 TUM)")
    p.add_argument("--preset", default="realtime", help="preset of the synthetic sweep")
    p.add_argument("--tum-preset", default=None, help="preset of the TUM sweep (realtime or "
                   "tum; default: --preset)")
    p.add_argument("--decoders", default=DECODERS)
    p.add_argument("--hidden", default=None, help="comma-separated widths (default: each "
                   "variant's own, e.g. 128 for swish-selu-mish-alt)")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--workers", type=int, default=0, help="default: the cores (1 thread each)")
    p.add_argument("--eval-points", type=int, default=100_000)
    p.add_argument("--eval-views", type=int, default=200)
    p.add_argument("--voxel", type=float, default=0.04, help="mesh voxel size in metres")
    p.add_argument("--noise", action="store_true", help="synthetic: simulated sensor noise")
    return p.parse_args(argv)


def _synthetic(args: argparse.Namespace) -> Path:
    frames = args.frames or 60
    out = args.work / f"seq-warehouse-{frames}f{'-noise' if args.noise else ''}"
    if not (out / "sequence.json").is_file():
        prepare("synthetic", out, options=PrepareOptions(
            frames=str(frames), resize="320x240", scene="warehouse", noise=args.noise, seed=0))
    return out


def _tum(args: argparse.Namespace) -> Path | None:
    if not TUM.is_dir():
        print(f"skipping TUM: {TUM.resolve()} is not present", file=sys.stderr)
        return None
    frames = args.frames or 150
    out = args.work / f"seq-tum_fr1_rpy-{frames}f"
    if not (out / "sequence.json").is_file():
        prepare(TUM, out, kind="tum", options=PrepareOptions(frames=f"0:{frames}:1"))
    return out


def _sweep(args: argparse.Namespace, name: str, sequence: Path, preset: str) -> SweepResult:
    spec = SweepSpec(
        sequence=sequence, out=args.work / f"sweep-{name}-{preset}",
        decoders=parse_names(args.decoders, "--decoders"),
        hidden=parse_ints(args.hidden, "--hidden"), seeds=args.seeds, preset=preset,
        overrides=("system.device=cpu", "system.threads=1", "realtime.offline=true",
                   f"mesh.voxel_size={args.voxel}"),
        eval_points=args.eval_points, eval_views=args.eval_views,
        workers=args.workers or available_cores())
    start = time.perf_counter()
    result = run_sweep(spec)
    print(f"\n## {name} ({sequence.name}, preset {preset}): "
          f"{time.perf_counter() - start:.0f} s\n\n{result.report.table}")
    for path in result.written:
        print(f"wrote {path}")
    for entry in result.failed:
        print(f"FAILED {entry.name}: {entry.error}", file=sys.stderr)
    return result


def main(argv: list[str] | None = None) -> int:
    args = _args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    datasets = parse_names(args.datasets, "--datasets")
    sections = [f"# Decoder study\n\n`python benchmarks/decoder_study.py "
                f"{' '.join(argv if argv is not None else sys.argv[1:])}` "
                f"({available_cores()} cores)\n"]
    try:
        for name in datasets:
            if name not in ("synthetic", "tum"):
                raise SlamError(f"--datasets: unknown '{name}' (valid: synthetic, tum)")
            seq = _synthetic(args) if name == "synthetic" else _tum(args)
            if seq is None:
                continue
            preset = args.preset if name == "synthetic" else (args.tum_preset or args.preset)
            result = _sweep(args, name, seq, preset)
            sections.append(f"## {name}: {seq.name}, preset `{preset}`\n\n{result.report.table}")
    except SlamError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    path = atomic_write_text(args.work / "decoder_study.md", "\n".join(sections))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
