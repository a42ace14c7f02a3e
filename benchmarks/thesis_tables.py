"""The thesis' Table 7.1 on the whole Replica office0 sequence at Co-SLAM's budget: `relu`
(Co-SLAM's decoder) against the thesis' section-7 "Our Method" (`thesis`), several seeds
each, scored against the fixed culled ground truth of Co-SLAM's protocol, with the thesis'
own column beside ours, the seed spread, Welch's p-value and the smallest difference the
seeds could detect at 80 % power.

    python -m benchmarks.thesis_tables [--work bench-out/thesis] [--seeds 3]
    python benchmarks/thesis_tables.py ...     # the same (the pinned studies' spelling)

Stages (each resumes; `--stage all`, the default, runs them in order):
- `prepare`: office0 rendered from the Replica mesh along all 2000 poses at 1200x680
  (`slam prepare MESH --trajectory traj.txt`) from ../shared/data, once, into WORK.
- `runs`: `slam run --preset replica --decoder D --seed S` at one torch thread for each
  variant and seed (seed-interleaved, so a partial study stays balanced), then `slam mesh
  --extract coslam`. A killed run resumes from its checkpoint; finished runs are skipped.
- `eval`: `slam eval --protocol coslam` of each meshed run at Co-SLAM's 200,000 samples
  (metrics.json) and again, mesh metrics only, at --dense-samples (metrics-dense.json).
- `tables`: WORK/table_7_1.md, and stdout: the thesis' column beside ours.
With `--stage all` each run is evaluated as soon as it is meshed.

`--record DIR` keeps the study across sessions: each evaluated run's figures are written to
DIR/VARIANT-sSEED.json (with the commit that ran it); a run with a record is not run again,
and the table reads the records, so a study whose work folder is gone goes on where it
stopped once the records are committed (docs/results/thesis-study/).

The study pins its code: run it from a checkout at a fixed commit (`git worktree add`), so
that later commits do not change it half-way; `--stage eval` and `--stage tables` may run
from a newer checkout (say which in the results page).

`--measure N` times the first N frames of one relu run and prints what the study costs.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

if not __package__:  # `python benchmarks/thesis_tables.py`, the pinned studies' command line
    sys.path[0] = str(Path(__file__).resolve().parents[1])

from benchmarks.common import BENCH_OUT, DATA, SHARED, commit
from slamcore.config import DecoderChoice, build_config
from slamcore.errors import SlamError
from slamcore.utils.atomic import atomic_write_text

OFFICE0 = DATA / "replica_office0_4frames"
THESIS_NUMBERS = SHARED / "reference" / "thesis_numbers.md"

#: Our variant of each Table 7.1 column (thesis label -> `--decoder`).
COLUMNS = {"Co-SLAM": "relu", "Our Method": "thesis"}
#: Table 7.1's rows: (thesis row label, metrics.json key, scale to the table's unit, lower better).
ROWS = (("Accuracy (cm, lower better)", "accuracy_m", 100.0, True),
        ("Completion (cm, lower better)", "completion_m", 100.0, True),
        ("Completion ratio (%, higher better)", "completion_ratio", 1.0, False),
        ("Depth L1 (cm, lower better)", "depth_l1_m", 100.0, True))
DENSE_ROWS = (("Accuracy at the dense count (cm)", "accuracy_m", 100.0, True),
              ("Completion at the dense count (cm)", "completion_m", 100.0, True))


def _args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                epilog=__doc__.split("\n\n", 1)[1],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--work", type=Path, default=BENCH_OUT / "thesis")
    p.add_argument("--sequence", type=Path, default=None,
                   help="a prepared office0 (default: WORK/office0-SIZE, prepared on the fly)")
    p.add_argument("--size", default="1200x680", help="render size WxH (Co-SLAM's: 1200x680)")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--variants", default=",".join(COLUMNS.values()))
    p.add_argument("--stage", default="all", choices=("all", "prepare", "runs", "eval", "tables"))
    p.add_argument("--threads", type=int, default=1, help="torch threads per run")
    p.add_argument("--device", default="cpu", choices=("cpu", "cuda"))
    p.add_argument("--dense-samples", type=int, default=1_600_000,
                   help="the second evaluation's sample count (floor under 0.4 cm on office0)")
    p.add_argument("--thesis-numbers", type=Path, default=THESIS_NUMBERS)
    p.add_argument("--record", type=Path, default=None, metavar="DIR",
                   help="write each evaluated run's figures to DIR/RUN.json; runs recorded "
                   "there are skipped and the table reads them")
    p.add_argument("--measure", type=int, default=0, metavar="N",
                   help="time N frames of one relu run and print the study's cost")
    return p.parse_args(argv)


def prepare(args: argparse.Namespace) -> Path:
    """The study's sequence: --sequence, or office0 rendered once into WORK."""
    if args.sequence is not None:
        return Path(args.sequence)
    from slamcore.workflows.prepare.prepare import prepare as prepare_sequence
    from slamcore.workflows.prepare.sources import PrepareOptions

    out = args.work / f"office0-{args.size}"
    if not (out / "sequence.json").is_file():
        if not OFFICE0.is_dir():
            raise SlamError(f"{OFFICE0} is missing: pass --sequence SEQ (office0 prepared by "
                            "`slam prepare office0_mesh.ply --trajectory traj.txt`)")
        prepare_sequence(OFFICE0 / "office0_mesh.ply", out, options=PrepareOptions(
            trajectory=OFFICE0 / "office0" / "traj.txt", size=args.size))
    return out


@dataclass(frozen=True)
class Run:
    variant: str
    seed: int
    path: Path
    record: Path | None = None

    def metrics(self, file: str) -> dict[str, object]:
        """metrics.json or metrics-dense.json of the run: its record's copy, else the file."""
        if self.record is not None and self.record.is_file():
            return dict(json.loads(self.record.read_text()).get(file, {}))
        path = self.path / file
        return dict(json.loads(path.read_text())) if path.is_file() else {}


def plan(args: argparse.Namespace) -> list[Run]:
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    return [Run(v, s, args.work / "runs" / f"{v}-s{s}",
                None if args.record is None else args.record / f"{v}-s{s}.json")
            for s in range(args.seeds) for v in variants]


def record(run: Run, seconds: float | None) -> None:
    """The run's figures into its record (metrics of both evaluations, commit, run time); a
    record once written is kept (a rerun of the stage must not replace the commit and the
    run time of the run that made it)."""
    if run.record is None or run.record.is_file() or not (run.path / "metrics.json").is_file():
        return
    body = {"variant": run.variant, "seed": run.seed, "commit": commit(),
            "run_seconds": seconds, "metrics.json": run.metrics("metrics.json"),
            "metrics-dense.json": run.metrics("metrics-dense.json")}
    run.record.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(run.record, json.dumps(body, indent=1, sort_keys=True) + "\n")
    _say(f"{run.path.name}: recorded in {run.record}")


def run_one(run: Run, sequence: Path, args: argparse.Namespace) -> float | None:
    """Run and mesh `run` unless done; the run's seconds (None when it was done already)."""
    from slamcore.workflows.mesh import mesh_run
    from slamcore.workflows.run.slam import SlamJob, run_job

    if run.record is not None and run.record.is_file():
        return None
    if not (run.path / "mesh.ply").is_file():
        cfg = build_config("replica", decoder=DecoderChoice(run.variant), overrides=[
            f"system.seed={run.seed}", f"system.threads={args.threads}",
            f"system.device={args.device}"])
        start = time.perf_counter()
        summary = run_job(SlamJob(sequence, run.path, cfg, "slam"))
        if not summary.finished:
            raise SlamError(f"{run.path}: the run stopped before its end")
        seconds = time.perf_counter() - start
        _say(f"{run.path.name}: ran in {seconds:.0f} s")
        mesh_run(run.path, extract="coslam")
        _say(f"{run.path.name}: meshed (Co-SLAM extraction)")
        return seconds
    return None


def evaluate(run: Run, args: argparse.Namespace) -> None:
    from slamcore.workflows.evaluate.evaluate import eval_config, evaluate_run

    if not (run.path / "mesh.ply").is_file() or (run.record is not None
                                                  and run.record.is_file()):
        return
    if not (run.path / "metrics.json").is_file():
        evaluate_run(run.path, eval_config(["eval.protocol=coslam"]))
    dense = run.path / "metrics-dense.json"
    if not dense.is_file():
        evaluate_run(run.path, eval_config(["eval.protocol=coslam", "eval.n_views=0",
                                            f"eval.samples={args.dense_samples}"]), dense)
    _say(f"{run.path.name}: evaluated")


def thesis_table(path: Path) -> dict[str, dict[str, str]]:
    """Table 7.1 of thesis_numbers.md as {row label: {column: cell}} (cells as printed)."""
    text = path.read_text()
    section = text.split("## Table 7.1", 1)[1].split("\n## ", 1)[0]
    lines = [ln for ln in section.splitlines() if ln.startswith("|")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    table: dict[str, dict[str, str]] = {}
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        table[cells[0]] = {}
        for name, cell in zip(head[1:], cells[1:]):
            table[cells[0]].setdefault(name, cell)  # the first "V/S Co-SLAM %" is Our Method's
    return table


def _metric(run: Run, file: str, key: str) -> float | None:
    value = run.metrics(file).get(key)
    return float(value) if isinstance(value, (int, float)) else None


def welch(a: list[float], b: list[float]) -> tuple[float | None, float | None]:
    """Welch's two-sided p-value and the smallest difference of means detectable at alpha 0.05
    with 80 % power, (t_0.975 + t_0.80) * standard error at Welch's degrees of freedom."""
    if len(a) < 2 or len(b) < 2:
        return None, None
    from scipy import stats

    va, vb = np.var(a, ddof=1) / len(a), np.var(b, ddof=1) / len(b)
    se = math.sqrt(va + vb)
    if se == 0:
        return None, 0.0
    df = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    p = float(stats.ttest_ind(a, b, equal_var=False).pvalue)
    return p, float((stats.t.ppf(0.975, df) + stats.t.ppf(0.80, df)) * se)


def _cell(values: list[float], n: int) -> str:
    if not values:
        return "not run"
    tail = "" if len(values) == n else f" (n={len(values)}/{n})"
    if len(values) == 1:
        return f"{values[0]:.4f}{tail}"
    return f"{np.mean(values):.4f} ± {np.std(values, ddof=1):.4f}{tail}"


def table_markdown(args: argparse.Namespace, runs: list[Run], command: str) -> str:
    thesis = thesis_table(args.thesis_numbers) if args.thesis_numbers.is_file() else {}
    head = "| metric | thesis: Co-SLAM | ours: relu | thesis: Our Method | ours: thesis | " \
           "ours: thesis − relu | Welch p | detectable at 80 % |\n|---|" + "---:|" * 7 + "\n"
    lines = []
    for rows, file in ((ROWS, "metrics.json"), (DENSE_ROWS, "metrics-dense.json")):
        for label, key, scale, _lower in rows:
            cols = {v: [m * scale for r in runs if r.variant == v
                        if (m := _metric(r, file, key)) is not None]
                    for v in COLUMNS.values()}
            base, ours = cols["relu"], cols["thesis"]
            p, mdd = welch(ours, base)
            diff = f"{np.mean(ours) - np.mean(base):+.4f}" if base and ours else "–"
            ref = thesis.get(label, {})
            lines.append(f"| {label} | {ref.get('Co-SLAM', '–')} | {_cell(base, args.seeds)} | "
                         f"{ref.get('Our Method', '–')} | {_cell(ours, args.seeds)} | {diff} | "
                         f"{'–' if p is None else f'{p:.3f}'} | "
                         f"{'–' if mdd is None else f'{mdd:.4f}'} |")
    floor = [m * 100 for r in runs
             if (m := _metric(r, "metrics.json", "accuracy_floor_m")) is not None]
    dense_floor = [m * 100 for r in runs
                   if (m := _metric(r, "metrics-dense.json", "accuracy_floor_m")) is not None]
    notes = (f"\nSampling floor of accuracy (the culled ground truth against itself): "
             f"{_cell(floor[:1], 1)} cm at 200,000 samples, {_cell(dense_floor[:1], 1)} cm at "
             f"{args.dense_samples:,} samples.\n")
    return (f"`{command}`\n\nThesis columns: its Table 7.1 (office3, single runs), from "
            f"{args.thesis_numbers}. Ours: office0, mean ± sample standard deviation over "
            f"seeds.\n\n" + head + "\n".join(lines) + "\n" + notes)


def measure(args: argparse.Namespace, sequence: Path) -> int:
    """Time --measure frames of one relu run; print the per-frame cost and the study's."""
    from slamcore.data.sequence import Sequence
    from slamcore.workflows.progress import ProgressEvent
    from slamcore.workflows.run.slam import SlamJob, run_job

    cfg = build_config("replica", decoder=DecoderChoice("relu"), overrides=[
        f"system.threads={args.threads}", f"system.device={args.device}"])
    marks: list[tuple[float, float]] = [(time.process_time(), time.perf_counter())]

    def tick(ev: ProgressEvent) -> None:  # one mark as each frame is done
        if ev.stage == "slam" and ev.done == len(marks):
            marks.append((time.process_time(), time.perf_counter()))

    run_job(SlamJob(sequence, args.work / f"measure-{time.strftime('%H%M%S')}", cfg, "slam",
                    stop_after=args.measure), tick)
    wall = [b[1] - a[1] for a, b in zip(marks, marks[1:])]
    cpu = [b[0] - a[0] for a, b in zip(marks, marks[1:])]
    n = len(Sequence(sequence))
    per = float(np.mean(wall[1:])) if len(wall) > 1 else float("nan")
    total = (wall[0] + per * (n - 1)) * len(plan(args))
    print(f"frame 0: {wall[0]:.1f} s wall ({cpu[0]:.1f} s CPU); then {per:.2f} s wall a frame "
          f"({np.mean(cpu[1:]):.2f} s CPU); the study's {len(plan(args))} runs of {n} frames: "
          f"about {total / 3600:.1f} h on this machine as loaded now, evaluation not included")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _args(argv)
    command = "python benchmarks/thesis_tables.py " + " ".join(
        argv if argv is not None else sys.argv[1:])
    try:
        runs = plan(args)
        needs_sequence = args.measure or args.stage in ("all", "prepare", "runs")
        sequence = prepare(args) if needs_sequence else Path()
        if args.measure:
            return measure(args, sequence)
        if args.stage == "all":  # each run evaluated and recorded as soon as it is meshed
            for run in runs:
                seconds = run_one(run, sequence, args)
                evaluate(run, args)
                record(run, seconds)
        elif args.stage == "runs":
            for run in runs:
                run_one(run, sequence, args)
        elif args.stage == "eval":
            for run in runs:
                evaluate(run, args)
                record(run, None)
        if args.stage in ("all", "eval", "tables"):
            text = table_markdown(args, runs, command)
            print(text)
            _say(f"wrote {atomic_write_text(args.work / 'table_7_1.md', text)}")
    except SlamError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


if __name__ == "__main__":
    sys.exit(main())
