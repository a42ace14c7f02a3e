"""How OpenMP's idle threads wait, and what it costs `slam run`: the whole command in a fresh
process per setting (GNU OpenMP reads its settings once, when torch loads it), alternated.

    python -m benchmarks.openmp_wait [SEQUENCE] [--runs 2] [--concurrent 1]
                                     [--setting passive --setting 30000 ...] [--out DIR]

SEQUENCE: a prepared folder, or a dataset `slam prepare` reads (default: TUM fr1/rpy, 150
frames, from ../shared/data). Each run is `slam run SEQ -o RUN --realtime --offline --force`
at the machine's default threads. Settings: `default` (what `slam` sets when the user sets
nothing: slamcore/workflows/openmp.py), `passive` (OMP_WAIT_POLICY=PASSIVE: sleep at once),
`active` (OMP_WAIT_POLICY=ACTIVE: spin for minutes), or a number N (GOMP_SPINCOUNT=N: spin N
times, about N / 100,000 ms, then sleep). `--concurrent K` starts K copies of each run at
once (a busy machine: K x threads on the cores). Prints the wall clock of the whole command,
the frame loop's seconds and frames/s, the final refinement's seconds and the ATE RMSE
(rigid alignment, as evo_ape -a) of every run.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from benchmarks.common import DATA, prepared_sequence
from slamcore.data.sequence import Sequence
from slamcore.eval.trajectory import ate
from slamcore.formats.trajectory import read_tum
from slamcore.workflows.openmp import WAIT_VARIABLES

SLAM = Path(sys.executable).parent / "slam"


@dataclass(frozen=True)
class RunFigures:
    wall_s: float
    loop_s: float
    fps: float
    refine_s: float
    ate_cm: float | None


def setting_env(setting: str) -> dict[str, str]:
    """The environment of one setting: the wait variables of `setting` only."""
    env = {k: v for k, v in os.environ.items() if k not in WAIT_VARIABLES}
    if setting in ("passive", "active"):
        env["OMP_WAIT_POLICY"] = setting.upper()
    elif setting != "default":
        env["GOMP_SPINCOUNT"] = str(int(setting))
    return env


def start(seq: Path, run: Path, setting: str) -> subprocess.Popen[bytes]:
    argv = [str(SLAM), "run", str(seq), "-o", str(run), "--realtime", "--offline", "--force"]
    return subprocess.Popen(argv, env=setting_env(setting), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)


def figures(seq: Path, run: Path, wall_s: float) -> RunFigures:
    timing = json.loads((run / "timing.json").read_text())
    gt = Sequence(seq).gt_trajectory()
    ate_cm = None if gt is None else 100 * ate(gt, read_tum(run / "poses.tum")).rmse
    return RunFigures(wall_s, timing["duration_s"], timing["fps"],
                      timing.get("refine_s") or 0.0, ate_cm)


def measure(seq: Path, out: Path, setting: str, concurrent: int) -> list[RunFigures]:
    """`concurrent` copies of the run with `setting`, started together."""
    runs = [out / f"{setting}-{k}" for k in range(concurrent)]
    t0 = time.perf_counter()
    procs = [start(seq, run, setting) for run in runs]
    walls = []
    for proc in procs:
        _, err = proc.communicate()
        walls.append(time.perf_counter() - t0)
        if proc.returncode != 0:
            raise SystemExit(f"slam run failed ({setting}):\n{err.decode()[-2000:]}")
    return [figures(seq, run, wall) for run, wall in zip(runs, walls)]


def spread(values: list[float], fmt: str) -> str:
    return (fmt % min(values) if min(values) == max(values)
            else f"{fmt % min(values)}-{fmt % max(values)}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sequence", nargs="?", type=Path, default=DATA / "tum_fr1_rpy_150")
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--concurrent", type=int, default=1)
    ap.add_argument("--setting", action="append", default=None)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    settings = args.setting or ["passive", "default"]
    out = args.out or Path(tempfile.mkdtemp(prefix="slam-openmp-"))
    seq = prepared_sequence(args.sequence)
    results: dict[str, list[RunFigures]] = {s: [] for s in settings}
    for r in range(args.runs):
        for setting in settings:
            for f in measure(seq, out, setting, args.concurrent):
                results[setting].append(f)
                ate_text = "-" if f.ate_cm is None else f"{f.ate_cm:.2f} cm"
                print(f"run {r + 1} {setting:>8}: wall {f.wall_s:5.1f} s | frame loop "
                      f"{f.loop_s:5.1f} s ({f.fps:5.2f} fps) | refinement {f.refine_s:4.1f} s"
                      f" | ATE {ate_text}", flush=True)
    print(f"\n{seq.name}, {args.runs} run(s) x {args.concurrent} at once per setting")
    print(f"{'setting':>8} | {'wall s':>11} | {'frame loop fps':>14} | {'refinement s':>12} | "
          f"{'ATE cm':>9}")
    for setting, rows in results.items():
        ates = [f.ate_cm for f in rows if f.ate_cm is not None]
        print(f"{setting:>8} | {spread([f.wall_s for f in rows], '%.1f'):>11} | "
              f"{spread([f.fps for f in rows], '%.1f'):>14} | "
              f"{spread([f.refine_s for f in rows], '%.1f'):>12} | "
              f"{spread(ates, '%.2f') if ates else '-':>9}"
              f"  (mean wall {statistics.mean(f.wall_s for f in rows):.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
