"""Accuracy and speed on long sequences, each prepared the way a user's own recording would
be (no ground-truth poses: bounds from the first frame, the run starts at identity) and, for
comparison, with its poses; beside Open3D's classical odometry on the same frames.

    python -m benchmarks.long_sequences [--work bench-out/long] [--label NAME]
        [--sequences 7scenes,office0,rpy,xyz] [--extra TUM_OR_7SCENES_FOLDER ...]
        [--prepared without,with] [--set KEY=VALUE ...] [--no-peers] [--out FILE.md]

Sequences (from ../shared/data, prepared once into WORK/seqs/):
- `7scenes`: the 1000 frames of 7-Scenes (Kinect v1, handheld), at 320x240;
- `office0`: Replica office0 rendered from its mesh along all 2000 poses at 320x181, with
  the sensor noise model (`--noise`, seed 0);
- `rpy`, `xyz`: the TUM fr1/rpy (150) and fr1/xyz (37) clips, at 320x240;
- `warehouse`: the generator's ground-vehicle drive (200 frames, 320x240, sensor noise);
- `--extra`: any TUM or 7-Scenes folder, at 320x240.
Each run is `slam run SEQ --realtime --offline [--set ...]` in a fresh process (the preset
the sequence's kind picks: `realtime-tum` for TUM, `realtime` otherwise), into
WORK/runs/LABEL/SEQ-PREPARED; a finished run is not run again (its row is re-read).
ATE is always scored against the sequence's own ground truth (its with-poses preparation):
RMSE after one rigid alignment of the whole path, then the RMSE of the first and the last
third of the frames under that alignment (the growth). fps end to end: frames over the wall
time of the whole command (start-up, first frame, refinement and writes included); "after
last frame" the final refinement's seconds (timing.json `refine_s`); peak
memory: the process' resident high-water mark (VmHWM). Peers (in this process, on the with-poses
preparation): Open3D's frame-to-frame hybrid RGB-D odometry (20/10/5 iterations), the peer
the issue names, and Open3D's frame-to-model dense SLAM (point-to-plane, 2 cm TSDF).

The table goes to stdout and to --out (default WORK/long_sequences-LABEL.md), with the
command, machine and date.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from benchmarks.common import BENCH_OUT, DATA, commit
from slamcore.data.sequence import Sequence
from slamcore.eval.trajectory import ate
from slamcore.formats.trajectory import Trajectory, read_tum
from slamcore.utils.atomic import atomic_write_text


@dataclass(frozen=True)
class Source:
    """How to prepare one benchmark sequence (arguments of slamcore's `prepare`)."""

    name: str
    path: Path
    resize: str | None = None
    trajectory: Path | None = None
    size: str | None = None
    noise: bool = False
    frames: str | None = None
    scene: str | None = None


def sources(names: list[str], extra: list[Path]) -> list[Source]:
    office0 = DATA / "replica_office0_4frames"
    known = {
        "7scenes": Source("7scenes", DATA / "sevenscenes_1000", resize="320x240"),
        "office0": Source("office0", office0 / "office0_mesh.ply", size="320x181",
                          trajectory=office0 / "office0" / "traj.txt", noise=True),
        "rpy": Source("rpy", DATA / "tum_fr1_rpy_150", resize="320x240"),
        "xyz": Source("xyz", DATA / "tum_fr1_xyz_37", resize="320x240"),
        "warehouse": Source("warehouse", Path("synthetic"), resize="320x240", noise=True,
                            frames="200", scene="warehouse"),
    }
    unknown = [n for n in names if n not in known]
    if unknown:
        raise SystemExit(f"unknown sequence {unknown} (valid: {', '.join(known)})")
    out = [known[n] for n in names if known[n].scene or known[n].path.exists()]
    return out + [Source(Path(p).resolve().name, Path(p), resize="320x240") for p in extra]


def prepared(src: Source, work: Path, with_poses: bool) -> Path:
    """The sequence prepared once into WORK/seqs/NAME-(with|without)."""
    from slamcore.workflows.prepare.prepare import PrepareOptions, prepare

    out = work / "seqs" / f"{src.name}-{'with' if with_poses else 'without'}"
    if not (out / "sequence.json").is_file():
        prepare(str(src.path) if src.scene else src.path, out, options=PrepareOptions(
            resize=src.resize, trajectory=src.trajectory, size=src.size, noise=src.noise,
            frames=src.frames, scene=src.scene, keep_poses=with_poses))
    return out


@dataclass(frozen=True)
class Row:
    sequence: str
    prepared: str
    method: str
    frames: int
    ate_cm: float
    first_third_cm: float
    last_third_cm: float
    fps_end_to_end: float
    fps_loop: float
    after_last_s: float
    peak_mb: float


def thirds(gt: Trajectory, est: Trajectory) -> tuple[float, float, float]:
    """ATE RMSE, and the RMSE of the first and last third of the frames under the one
    alignment of the whole path (cm)."""
    result = ate(gt, est)
    e, k = result.errors, max(1, len(result.errors) // 3)
    rms = lambda x: float(np.sqrt(np.mean(x ** 2)) * 100)  # noqa: E731
    return result.rmse * 100, rms(e[:k]), rms(e[-k:])


def run_slam(seq: Path, out: Path, sets: list[str]) -> tuple[float, float]:
    """`slam run SEQ --realtime --offline` in a fresh process: (wall s, peak RSS MB). The
    peak is the child's own high-water mark (VmHWM, read while it runs): a forked child's
    rusage would count the pages of this process, which may hold a peer's TSDF."""
    cmd = [sys.executable, "-c", "from cli.app import main; main()", "run", str(seq), "-o",
           str(out), "--realtime", "--offline", "--force"]
    for item in sets:
        cmd += ["--set", item]
    out.parent.mkdir(parents=True, exist_ok=True)
    peak = 0.0
    with open(out.with_suffix(".log"), "w") as log:
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
        while proc.poll() is None:
            peak = max(peak, _high_water_mb(proc.pid))
            time.sleep(0.5)
        wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed (see {out.with_suffix('.log')})")
    return wall, peak


def _high_water_mb(pid: int) -> float:
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return 0.0
    line = next((ln for ln in text.splitlines() if ln.startswith("VmHWM:")), "VmHWM: 0 kB")
    return float(line.split()[1]) / 1024


def slam_row(name: str, prep: str, seq: Path, gt: Trajectory, out: Path, sets: list[str]
             ) -> Row:
    saved = out.with_suffix(".json")
    if saved.is_file() and (out / "poses.tum").is_file():
        return Row(**json.loads(saved.read_text()))
    wall, peak = run_slam(seq, out, sets)
    timing = json.loads((out / "timing.json").read_text())
    frames = int(timing.get("frames", len(Sequence(seq))))
    loop_s = float(timing.get("duration_s", wall))
    total, first, last = thirds(gt, read_tum(out / "poses.tum"))
    row = Row(name, prep, "slam --realtime", frames, total, first, last, frames / wall,
              frames / loop_s if loop_s > 0 else float("nan"),
              float(timing.get("refine_s", 0.0)), peak)
    atomic_write_text(saved, json.dumps(asdict(row), indent=2) + "\n")
    return row


def peer_rows(name: str, seq: Path, gt: Trajectory, dense: bool) -> list[Row]:
    """Open3D's frame-to-frame hybrid odometry, and with `dense` its frame-to-model SLAM."""
    from benchmarks.classical import ClassicalOptions, run_classical, run_dense_slam

    sequence = Sequence(seq)
    rows = []
    runs = [("Open3D frame-to-frame (hybrid)", lambda: run_classical(sequence, ClassicalOptions(
        method="hybrid", iterations=20, tsdf=False)))]
    if dense:
        runs.append(("Open3D frame-to-model (TSDF)",
                     lambda: run_dense_slam(sequence, ClassicalOptions(iterations=6))))
    for label, run in runs:
        result = run()
        total, first, last = thirds(gt, result.trajectory)
        rows.append(Row(name, "with", label, result.frames, total, first, last, result.fps,
                        result.fps, 0.0, float("nan")))
    return rows


def table(rows: list[Row]) -> str:
    head = ("| sequence | prepared | method | frames | ATE RMSE cm | first third | last third "
            "| fps end to end | fps loop | after last frame s | peak MB |\n|---|---|---|"
            + "---:|" * 8 + "\n")
    body = "".join(
        f"| {r.sequence} | {r.prepared} poses | {r.method} | {r.frames} | {r.ate_cm:.2f} | "
        f"{r.first_third_cm:.2f} | {r.last_third_cm:.2f} | {r.fps_end_to_end:.1f} | "
        f"{r.fps_loop:.1f} | {r.after_last_s:.1f} | "
        f"{'-' if np.isnan(r.peak_mb) else f'{r.peak_mb:.0f}'} |\n" for r in rows)
    return head + body


def spread(rows: list[Row]) -> str:
    """Per sequence and preparation: the ATE of each repeat, and max - min as a share of
    the mean."""
    groups: dict[tuple[str, str], list[float]] = {}
    for r in rows:
        if r.method.startswith("slam"):
            groups.setdefault((r.sequence, r.prepared), []).append(r.ate_cm)
    lines = ["\n| sequence | prepared | runs | ATE RMSE cm, each run | spread (max - min) / mean |",
             "|---|---|---:|---|---:|"]
    for (name, prep), values in groups.items():
        rel = (max(values) - min(values)) / float(np.mean(values)) * 100
        lines.append(f"| {name} | {prep} poses | {len(values)} | "
                     f"{', '.join(f'{v:.2f}' for v in values)} | {rel:.1f} % |")
    return "\n".join(lines) + "\n"


def _args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                epilog=__doc__.split("\n\n", 1)[1],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--work", type=Path, default=BENCH_OUT / "long")
    p.add_argument("--label", default="preset", help="names this variant's run folders")
    p.add_argument("--sequences", default="7scenes,office0,rpy,xyz,warehouse")
    p.add_argument("--extra", type=Path, action="append", default=[])
    p.add_argument("--prepared", default="without,with")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--repeat", type=int, default=1, help="run each command this many times "
                   "(the same command, the preset's threads): the run-to-run spread")
    p.add_argument("--no-peers", action="store_true")
    p.add_argument("--peers", default="7scenes,rpy,xyz",
                   help="the sequences Open3D's frame-to-frame odometry runs on")
    p.add_argument("--dense-peers", default="7scenes,xyz",
                   help="the sequences Open3D's frame-to-model SLAM runs on (libOpen3D 0.20 "
                   "segfaulted on fr1/rpy here, and took hours on office0's 2000 frames)")
    p.add_argument("--out", type=Path, default=None)
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = _args(argv)
    command = "python -m benchmarks.long_sequences " + " ".join(
        argv if argv is not None else sys.argv[1:])
    rows: list[Row] = []
    for src in sources([s for s in args.sequences.split(",") if s], args.extra):
        with_seq = prepared(src, args.work, True)
        gt = Sequence(with_seq).gt_trajectory()
        if gt is None:
            raise SystemExit(f"{src.path} has no ground truth to score against")
        for prep in [p for p in args.prepared.split(",") if p]:
            seq = with_seq if prep == "with" else prepared(src, args.work, False)
            for r in range(args.repeat):
                label = args.label if r == 0 else f"{args.label}-r{r}"
                out = args.work / "runs" / label / f"{src.name}-{prep}"
                rows.append(slam_row(src.name, prep, seq, gt, out, args.sets))
                print(table(rows[-1:]).splitlines()[-1], flush=True)
        if not args.no_peers and src.name in args.peers.split(","):
            rows += peer_rows(src.name, with_seq, gt, src.name in args.dense_peers.split(","))
    text = (f"`{command}` (label `{args.label}`; `--set` {' '.join(args.sets) or 'none'})\n\n"
            f"Machine: {platform.node()}, {os.cpu_count()} cores, {platform.processor() or platform.machine()}; "
            f"{time.strftime('%Y-%m-%d %H:%M')}; commit {commit()}.\n\n" + table(rows)
            + (spread(rows) if args.repeat > 1 else ""))
    out = args.out or args.work / f"long_sequences-{args.label}.md"
    atomic_write_text(out, text)
    print(text)
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
