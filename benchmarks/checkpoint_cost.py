"""What checkpoints cost, in two parts:

- `frames`: the frame loop's checkpoints. The main thread's time in each checkpoint
  (`save_checkpoint`, timed from outside) with `system.background_writes` off and on,
  alternated in pairs, and with `--live` how many frames a live run (frames arriving at
  their timestamps) processes with each. `slam run --realtime --offline` (every frame, a
  checkpoint after every mapping step), one thread, no final refinement. SEQUENCE: a
  prepared folder or a dataset `slam prepare` reads (default: TUM fr1/rpy, 150 frames, from
  the shared data, prepared once into bench-out/sequences/).
- `refine`: CPU seconds of one final-refinement iteration against one part-way checkpoint of
  it (refine.pt: `SlamSystem.refine_state` + torch.save + the atomic write), per preset, on
  one thread, after mapping the first frames of a sequence at their ground-truth poses.

    python -m benchmarks.checkpoint_cost frames [SEQUENCE] [--pairs 2] [--preset realtime-tum]
                                                [--live] [--out DIR]
    python -m benchmarks.checkpoint_cost refine [--sequence sample_data] [--presets quick,synthetic]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import torch

import slamcore.workflows.run.frame_loop as frame_loop
import slamcore.workflows.run.slam as slam_workflow
from benchmarks.common import DATA, SAMPLE, markdown_table, prepared_sequence, stopwatch
from slamcore.checkpoint import RunFolder
from slamcore.config import build_config
from slamcore.data.sequence import Sequence
from slamcore.field.field import SceneField
from slamcore.slam.frames import FrameTensors
from slamcore.slam.system import Mode, SlamSystem
from slamcore.utils.runtime import make_generator
from slamcore.workflows.run.slam import SlamJob, SlamSummary, run_job

# ---------------------------------------------------------------- the frame loop's


@contextmanager
def timed_saves() -> Iterator[list[float]]:
    """`save_checkpoint` wherever the run calls it (the frame loop and the job's end), the
    main thread's seconds in each call recorded."""
    seconds: list[float] = []
    inner = frame_loop.save_checkpoint

    def save(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            seconds.append(time.perf_counter() - start)

    modules = (frame_loop, slam_workflow)
    for module in modules:
        module.save_checkpoint = save  # type: ignore[attr-defined]
    try:
        yield seconds
    finally:
        for module in modules:
            module.save_checkpoint = inner  # type: ignore[attr-defined]


def one_run(seq: Path, out: Path, preset: str, background: bool, live: bool
            ) -> tuple[SlamSummary, list[float]]:
    cfg = build_config(preset, overrides=[
        "system.threads=1", "mapping.final_iterations=0", "realtime.enabled=true",
        f"realtime.offline={str(not live).lower()}",
        f"system.background_writes={str(background).lower()}"])
    with timed_saves() as seconds:
        summary = run_job(SlamJob(seq, out, cfg, "slam", force=True))
    return summary, seconds


def frames_part(args: argparse.Namespace) -> None:
    out = args.out or Path(tempfile.mkdtemp(prefix="slam-checkpoints-"))
    seq = prepared_sequence(args.sequence)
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
    header = ["checkpoints written", "main thread per checkpoint (mean)", "per run (mean)"]
    table = []
    for name, runs in rows.items():
        flat = [s for run in runs for s in run]
        per_run = statistics.mean(sum(run) for run in runs)
        table.append([name, f"{1000 * statistics.mean(flat):.1f} ms", f"{per_run:.2f} s",
                      *(["; ".join(live[name])] if args.live else [])])
    print(markdown_table(header + (["live run"] if args.live else []), table,
                         [False, True, True] + ([False] if args.live else [])))


# ---------------------------------------------------------------- the refinement's


def refine_row(name: str, seq: Sequence, frames: int, iterations: int, saves: int
               ) -> list[str]:
    cfg = build_config(name, overrides=["system.threads=1", "mapping.first_iterations=5",
                                        f"mapping.final_iterations={iterations}"])
    bounds = torch.as_tensor(seq.bounds, dtype=torch.float32)
    field = SceneField(cfg.field, bounds, make_generator(0))
    field.warm_up(torch.device("cpu"))
    system = SlamSystem(cfg, field, seq.intrinsics, bounds, make_generator(0), Mode.MAP)
    assert seq.gt_poses is not None
    for i in range(frames):
        system.process(FrameTensors.from_frame(seq.frame(i), torch.device("cpu")),
                       torch.from_numpy(seq.gt_poses[i]).float())
    refinement = system.refinement()
    assert refinement is not None
    with stopwatch() as refine:
        system.refine(None, refinement)
    cpu, wall = [], []
    with tempfile.TemporaryDirectory() as tmp:
        run = RunFolder(Path(tmp))
        for _ in range(saves):
            with stopwatch() as save:
                path = run.save_tensors(RunFolder.REFINE,
                                        {"system": system.refine_state(refinement)})
            cpu.append(save.cpu_s)
            wall.append(save.wall_s)
        size = path.stat().st_size / 1e6
    return [name, f"{refine.cpu_s / iterations * 1e3:.1f} ms",
            f"{min(cpu) * 1e3:.1f}-{max(cpu) * 1e3:.1f} ms",
            f"{min(wall) * 1e3:.0f}-{max(wall) * 1e3:.0f} ms", f"{size:.1f} MB"]


def refine_part(args: argparse.Namespace) -> None:
    torch.set_num_threads(1)
    seq = Sequence(args.sequence)
    rows = []
    for name in args.presets.split(","):
        rows.append(refine_row(name, seq, args.frames, args.iterations, args.saves))
        print(" | ".join(rows[-1]), flush=True)
    print(markdown_table(["preset", "iteration (CPU)", "refine.pt save (CPU)", "save (wall)",
                          "refine.pt"], rows))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    parts = ap.add_subparsers(dest="part", required=True)
    frames = parts.add_parser("frames", help="the frame loop's checkpoints")
    frames.add_argument("sequence", nargs="?", type=Path, default=DATA / "tum_fr1_rpy_150")
    frames.add_argument("--pairs", type=int, default=2)
    frames.add_argument("--preset", default="realtime-tum")
    frames.add_argument("--live", action="store_true")
    frames.add_argument("--out", type=Path, default=None)
    refine = parts.add_parser("refine", help="the final refinement's checkpoint")
    refine.add_argument("--sequence", type=Path, default=SAMPLE)
    refine.add_argument("--presets", default="quick,synthetic")
    refine.add_argument("--frames", type=int, default=6)
    refine.add_argument("--iterations", type=int, default=20)
    refine.add_argument("--saves", type=int, default=5)
    args = ap.parse_args(argv)
    run: Callable[[argparse.Namespace], None] = (frames_part if args.part == "frames"
                                                 else refine_part)
    run(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
