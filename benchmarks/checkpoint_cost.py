"""What the frame loop's checkpoints cost the frames: the main thread's time in each
checkpoint (`save_checkpoint` as slamcore.workflows.run.slam calls it, timed from outside) with
`system.background_writes` off and on, alternated in pairs, and how many frames a live run
(frames arriving at their timestamps) processes with each.

    python benchmarks/checkpoint_cost.py [SEQUENCE] [--pairs 2] [--preset realtime-tum]
                                         [--live] [--out DIR]

SEQUENCE: a prepared folder, or a dataset `slam prepare` reads (default: TUM fr1/rpy, 150
frames, from ../shared/data). `slam run --realtime --offline` (every frame, a checkpoint after
every mapping step), one thread, no final refinement. With `--live` each pair also runs live
(`realtime.offline=false`) and counts the frames processed and dropped.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import slamcore.workflows.run.slam as slam_workflow
from slamcore.config import build_config
from slamcore.workflows.prepare.prepare import prepare
from slamcore.workflows.run.slam import SlamJob, SlamSummary, run_job

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def timed_saves(seconds: list[float]) -> Callable[..., Any]:
    """`save_checkpoint`, recording the main thread's seconds in each call."""
    inner = slam_workflow.save_checkpoint

    def save(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            seconds.append(time.perf_counter() - start)

    return save


def one_run(seq: Path, out: Path, preset: str, background: bool, live: bool
            ) -> tuple[SlamSummary, list[float]]:
    cfg = build_config(preset, overrides=[
        "system.threads=1", "mapping.final_iterations=0", "realtime.enabled=true",
        f"realtime.offline={str(not live).lower()}",
        f"system.background_writes={str(background).lower()}"])
    seconds: list[float] = []
    original = slam_workflow.save_checkpoint
    slam_workflow.save_checkpoint = timed_saves(seconds)  # type: ignore[assignment]
    try:
        summary = run_job(SlamJob(seq, out, cfg, "slam", force=True))
    finally:
        slam_workflow.save_checkpoint = original  # type: ignore[assignment]
    return summary, seconds


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sequence", nargs="?", type=Path, default=DATA / "tum_fr1_rpy_150")
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--preset", default="realtime-tum")
    ap.add_argument("--live", action="store_true")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="slam-checkpoints-"))
    seq = args.sequence
    if not (seq / "sequence.json").is_file():
        seq = prepare(seq, out / "sequence").sequence_dir
    rows: dict[str, list[list[float]]] = {"direct": [], "background": []}
    live: dict[str, list[str]] = {"direct": [], "background": []}
    for pair in range(args.pairs):
        for name in ("direct", "background"):
            summary, seconds = one_run(seq, out / name, args.preset, name == "background",
                                       live=False)
            rows[name].append(seconds)
            print(f"pair {pair + 1} {name:10s}: {len(seconds)} checkpoints, mean "
                  f"{1000 * statistics.mean(seconds):.1f} ms, total {sum(seconds):.2f} s; "
                  f"frames {summary.duration_s:.1f} s ({summary.fps:.2f} fps)", flush=True)
            if args.live:
                done, _ = one_run(seq, out / f"{name}-live", args.preset,
                                  name == "background", live=True)
                live[name].append(f"{done.frames} processed / {done.dropped} dropped")
                print(f"pair {pair + 1} {name:10s} live: {live[name][-1]}", flush=True)
    print(f"\n{seq}, preset {args.preset}, one thread, {args.pairs} pairs alternated")
    print("| checkpoints written | main thread per checkpoint (mean) | per run (mean) |"
          + (" live run |" if args.live else ""))
    print("|---|---:|---:|" + ("---|" if args.live else ""))
    for name, runs in rows.items():
        flat = [s for run in runs for s in run]
        per_run = statistics.mean(sum(run) for run in runs)
        cell = f" {'; '.join(live[name])} |" if args.live else ""
        print(f"| {name} | {1000 * statistics.mean(flat):.1f} ms | {per_run:.2f} s |{cell}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
