"""The product's commands on the bundled sample, each timed from a fresh process (issue 17),
and the cost per frame of every preset (docs/results/speed.md "Presets and what they cost").

    python -m benchmarks.commands                  # the command table
    python -m benchmarks.commands --presets        # also the preset table (slow: the
                                                   # Co-SLAM presets' first frames)
    python -m benchmarks.commands --skip demo      # leave a command out
    python -m benchmarks.commands --repeat 5       # the evaluations 5 times: their median
    python -m benchmarks.commands --skip run --skip demo --skip help --presets --preset quick

Commands, in order, in a fresh working folder (so `slam run`'s default run folder is new):
`slam --help`; `slam run --decoder swish-selu-mish --hidden 32` (no sequence: sample_data/,
its default preset); `slam mesh RUN`; `slam eval RUN/mesh.ply --gt sample_data/gt_mesh.ply`;
`slam eval RUN`; `./scripts/demo` (the venv exists). Wall clock of the whole process,
start-up and imports included, and its CPU time (user + system, children included: on an
idle 2-core machine the wall time lies between CPU/2 and CPU). On a shared machine the wall
times are pessimistic; CPU times much less so, and the quality figures (ATE, accuracy,
completion) do not depend on the load.

The preset table runs each preset on a 10-frame 320x240 warehouse drive from the generator
(the sample's scene and size) in this process: the first frame, the mean of the frames
after it, and one final-refinement iteration (the first 20 timed, then stopped).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from benchmarks.common import ROOT, SAMPLE

BIN = Path(sys.executable).parent
TARGETS = {"run": 60.0, "eval-mesh": 15.0, "eval-run": 20.0, "demo": 60.0, "help": 1.0}


@dataclass(frozen=True)
class Timed:
    name: str
    command: str
    seconds: float
    rc: int
    note: str = ""
    cpu_s: float = 0.0  # user + system CPU time of the process and its children


def _time(name: str, argv: list[str], cwd: Path, note: str = "") -> Timed:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(argv, cwd=cwd, capture_output=True, text=True,
                          env={**os.environ, "COLUMNS": "200"})
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        print(proc.stdout[-2000:], proc.stderr[-2000:], file=sys.stderr)
    shown = " ".join(a if "/" not in a else Path(a).name for a in argv)
    return Timed(name, shown, seconds, proc.returncode, note, cpu)


def _metrics(path: Path) -> str:
    if not path.is_file():
        return ""
    m = json.loads(path.read_text())
    parts = []
    for key, label, scale, unit in (("ate_rmse_m", "ATE", 100, "cm"),
                                    ("accuracy_m", "acc", 100, "cm"),
                                    ("completion_m", "comp", 100, "cm"),
                                    ("completion_ratio", "ratio", 1, "%")):
        if m.get(key) is not None:
            parts.append(f"{label} {m[key] * scale:.2f} {unit}")
    return ", ".join(parts)


class _Rows(list):  # type: ignore[type-arg]
    """Rows printed as they are measured (a long command does not hide the others)."""

    def append(self, row: Timed) -> None:  # type: ignore[override]
        super().append(row)
        print_row(row)


def commands(work: Path, skip: set[str], repeat: int = 1) -> list[Timed]:
    slam = str(BIN / "slam")
    rows = _Rows()
    print_header()
    if "help" not in skip:
        rows.append(_time("help", [slam, "--help"], work))
    run = work / "slam-out" / "sample_data" / "quick-swish-selu-mish"
    if "run" not in skip:
        rows.append(_time("run", [slam, "run", "--decoder", "swish-selu-mish", "--hidden", "32"],
                          work))
        rows.append(_time("mesh", [slam, "mesh", str(run)], work))
    for _ in range(repeat):  # the evaluations again on the same run folder (their spread)
        if "eval-mesh" not in skip and (run / "mesh.ply").is_file():
            out = work / "eval-mesh" / "metrics.json"
            row = _time("eval-mesh", [slam, "eval", str(run / "mesh.ply"), "--gt",
                                      str(SAMPLE / "gt_mesh.ply"), "-o", str(out)], work)
            rows.append(Timed(row.name, row.command, row.seconds, row.rc, _metrics(out),
                              row.cpu_s))
        if "eval-run" not in skip and (run / "mesh.ply").is_file():
            row = _time("eval-run", [slam, "eval", str(run)], work)
            rows.append(Timed(row.name, row.command, row.seconds, row.rc,
                              _metrics(run / "metrics.json"), row.cpu_s))
    if "demo" not in skip:
        row = _time("demo", [str(ROOT / "scripts" / "demo"), "-o", str(work / "demo")], work)
        rows.append(Timed(row.name, row.command, row.seconds, row.rc,
                          _metrics(work / "demo" / "metrics.json"), row.cpu_s))
    return rows


def print_header() -> None:
    print("| command | wall time | CPU time | target (wall) | rc | quality |")
    print("|---|---:|---:|---:|---:|---|", flush=True)


def print_row(r: Timed) -> None:
    target = f"< {TARGETS[r.name]:g} s" if r.name in TARGETS else ""
    print(f"| `{r.command}` | {r.seconds:.1f} s | {r.cpu_s:.1f} s | {target} | {r.rc} | "
          f"{r.note} |", flush=True)


@dataclass(frozen=True)
class PresetCost:
    preset: str
    first_s: float
    per_frame_s: float
    refine_iterations: int
    per_iteration_s: float


def preset_cost(name: str, seq: Path, run: Path) -> PresetCost:
    """One preset on `seq`: first frame, mean later frame, mean refinement iteration."""
    from slamcore.config import build_config
    from slamcore.workflows.progress import REFINE_STAGE, ProgressEvent
    from slamcore.workflows.run.slam import SlamJob, run_job

    cfg = build_config(name, overrides=["system.device=cpu", "realtime.offline=true"])
    frame_times: list[float] = []
    refine: list[float] = []
    clock = {"t": time.perf_counter()}

    def on_event(ev: ProgressEvent) -> None:
        now = time.perf_counter()
        if ev.stage == cfg_mode and ev.done > len(frame_times) and ev.done > 0:
            frame_times.append(now - clock["t"])
            clock["t"] = now
        elif ev.stage == REFINE_STAGE and ev.done > 0:
            refine.append(now)
        elif ev.stage == "kernel" and ev.done == 1:
            clock["t"] = now

    cfg_mode = "slam"
    shutil.rmtree(run, ignore_errors=True)
    job = SlamJob(seq, run, cfg, "slam", should_stop=lambda: len(refine) >= 3)
    run_job(job, on_event)
    per_it = (refine[-1] - refine[0]) / (10 * (len(refine) - 1)) if len(refine) > 1 else 0.0
    later = frame_times[1:]
    return PresetCost(name, frame_times[0], sum(later) / max(len(later), 1),
                      cfg.mapping.final_iterations, per_it)


def presets(work: Path, names: list[str]) -> list[PresetCost]:
    from slamcore.config import PRESETS
    from slamcore.workflows.prepare.prepare import PrepareOptions, prepare

    seq = work / "warehouse-10"
    prepare("synthetic", seq, options=PrepareOptions(frames="10", resize="320x240",
                                                     scene="warehouse", seed=0))
    return [preset_cost(name, seq, work / f"preset-{name}") for name in names or PRESETS]


def print_presets(rows: list[PresetCost]) -> None:
    print("| preset | first frame | each later frame | final refinement | 40 frames (sample) |")
    print("|---|---:|---:|---:|---:|")
    for r in rows:
        refine = r.refine_iterations * r.per_iteration_s
        total = r.first_s + 39 * r.per_frame_s + refine
        ref = (f"{r.refine_iterations} x {1000 * r.per_iteration_s:.0f} ms = {refine:.0f} s"
               if r.refine_iterations else "none")
        print(f"| `{r.preset}` | {r.first_s:.1f} s | {r.per_frame_s:.2f} s | {ref} | "
              f"~{total:.0f} s |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip", action="append", default=[],
                    choices=["help", "run", "eval-mesh", "eval-run", "demo"])
    ap.add_argument("--repeat", type=int, default=1, metavar="N",
                    help="run the two evaluations N times each (then their median)")
    ap.add_argument("--presets", action="store_true", help="also the preset cost table")
    ap.add_argument("--preset", action="append", default=[],
                    help="with --presets: only this preset (repeatable)")
    ap.add_argument("--work", type=Path, default=None, help="working folder (default: temp)")
    args = ap.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="slam-commands-"))
    work.mkdir(parents=True, exist_ok=True)
    print(f"working folder {work}; {os.cpu_count()} cores; wall clock from a fresh process")
    rows = commands(work, set(args.skip), max(1, args.repeat))
    if args.repeat > 1:
        print()
        for name in ("eval-mesh", "eval-run"):
            times = sorted(r.seconds for r in rows if r.name == name)
            if times:
                print(f"{name}: median {statistics.median(times):.1f} s, "
                      f"{times[0]:.1f}-{times[-1]:.1f} s over {len(times)} runs")
    if args.presets:
        print()
        print_presets(presets(work, args.preset))


if __name__ == "__main__":
    main()
