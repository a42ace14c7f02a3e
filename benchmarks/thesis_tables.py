"""The thesis' decoder study at Co-SLAM's budget: Table 6.1 (every variant) and Table 7.1
(relu vs swish-selu-mish-2 vs swish-selu-mish-alt, plus swish-selu-mish), from ONE
resumable `slam sweep` with the `replica` preset (neural tracking: a decoder changes the
trajectory too) and the Co-SLAM evaluation protocol.

Run (CPU, this machine; every 2nd of office0's first 250 frames, see --frames):
    python benchmarks/thesis_tables.py [SEQUENCE] [--work bench-out/thesis]
On a GPU, all 2000 frames:
    python benchmarks/thesis_tables.py SEQUENCE --frames all --device cuda --workers 1

SEQUENCE is a prepared sequence (default /work/seqs/office0-600x340: office0 rendered from the
Replica mesh by `slam prepare MESH --trajectory TRAJ`). --frames makes a subset of it once,
WORK/seq-<frames>/ (`all`: the sequence itself). The sweep folder is WORK/sweep-<frames>-<device>/.

Order of the work: the four Table 7.1 variants with --seeds71 seeds each come first, then
the other Table 6.1 rows with --seeds61 seeds, cheapest first; the 256/512-wide rows last,
and only with --wide (the default on cuda).

Resume: run the same command again; finished runs are skipped, a killed run continues from
its last checkpoint, a failed one is retried. A sweep folder made with other settings is
refused with the differing keys named.

Tables from a finished or partial sweep, running nothing (safe while the sweep runs):
    python benchmarks/thesis_tables.py [SEQUENCE] [same --work/--frames/--device] --tables-only
They go to WORK/thesis_tables-<frames>-<device>.md (markdown for the README) and to stdout;
missing runs are marked, never averaged away. Only the Table 7.1 runs: --only 7.1.

Across machines or sessions whose scratch disk is not kept (only the repository is):
    python benchmarks/thesis_tables.py [same options] --archive   # finished runs' results
    python benchmarks/thesis_tables.py [same options] --restore   # back, then resume
--archive copies sweep.json and each finished run's manifest, metrics, timing and
trajectory (no field, no mesh) to RESULTS (default benchmarks/results/thesis-<frames>-<device>,
committed), with the tables; --restore copies them into the sweep folder before anything
runs, so the sweep skips them. Unfinished runs are not archived: they start again.

The thesis' own numbers are not in this repository and no source of them was found, so no
thesis column is printed (never invent them).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from dataclasses import replace
from pathlib import Path

from slamcore.data.subset import subset_sequence
from slamcore.errors import SlamError
from slamcore.utils.atomic import atomic_write_text
from slamcore.utils.runtime import available_cores
from slamcore.workflows.slam import SlamJob, run_job
from slamcore.workflows.sweep import run_sweep, sweep_results
from slamcore.workflows.sweep_archive import ArchiveResult, archive_sweep, restore_sweep
from slamcore.workflows.sweep_plan import SweepSpec, parse_variants, plan_sweep
from slamcore.workflows.sweep_report import IMPROVEMENT_NOTE, aggregate, markdown_report_table

DEFAULT_SEQUENCE = Path("/work/seqs/office0-600x340")
DEFAULT_FRAMES = "0:250:2"
#: Where --archive keeps a study's results in the repository.
RESULTS = Path(__file__).resolve().parent / "results"

#: Table 7.1: Co-SLAM's decoder, the thesis' "Our Method" (2 layers, hidden 32), its
#: -alt reading (hidden 128, SDF 5 / colour 3 layers) and the 4-layer rule.
TABLE_71 = ("relu", "swish-selu-mish-2", "swish-selu-mish-alt", "swish-selu-mish")

#: Table 6.1's other rows with a definite meaning: each single activation, then the
#: "width+layers" rows read as hidden width + linear layers of both networks under the
#: thesis' rule (both readings ours), cheapest first.
SINGLE = ("sigmoid", "selu", "elu", "softplus", "tanh", "mish", "leakyrelu", "gelu", "swish")
WIDTH_DEPTH = ((64, 6), (128, 3), (64, 10))
#: The 256/512-wide rows: 20-1000x relu's MLP cost, out of a CPU's reach (see the README).
WIDE = ((256, 13), (512, 6), (512, 13))


def variants_text(seeds71: int, seeds61: int, only71: bool = False, wide: bool = True) -> str:
    """The sweep's --variants list in the order of the work."""
    items = [f"{d}:s{seeds71}" for d in TABLE_71]
    if not only71:
        items += [f"{d}:s{seeds61}" for d in SINGLE]
        rows = WIDTH_DEPTH + (WIDE if wide else ())
        items += [f"swish-selu-mish:h{h}:l{n}:s{seeds61}" for h, n in rows]
    return ",".join(items)


def _args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                epilog=__doc__.split("\n\n", 1)[1],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sequence", nargs="?", type=Path, default=DEFAULT_SEQUENCE)
    p.add_argument("--work", type=Path, default=Path("bench-out/thesis"))
    p.add_argument("--frames", default=DEFAULT_FRAMES,
                   help=f"START:STOP:STEP subset of SEQUENCE, or all (default {DEFAULT_FRAMES})")
    p.add_argument("--device", default="cpu", choices=("cpu", "cuda"))
    p.add_argument("--workers", type=int, default=0,
                   help="parallel runs (default: the cores on CPU, one thread each; 1 on cuda)")
    p.add_argument("--threads", type=int, default=0, help="torch threads per run "
                   "(default: cores / workers)")
    p.add_argument("--protocol", default="coslam",
                   help="eval.protocol: coslam (default) or own; '' leaves the preset's")
    p.add_argument("--seeds71", type=int, default=3, help="seeds of the Table 7.1 variants")
    p.add_argument("--seeds61", type=int, default=1, help="seeds of the other Table 6.1 rows")
    p.add_argument("--only", choices=("7.1",), help="only the Table 7.1 runs")
    p.add_argument("--wide", action=argparse.BooleanOptionalAction, default=None,
                   help="include the 256/512-wide Table 6.1 rows (default: on cuda only; on "
                   "this CPU one of them takes hours per run)")
    p.add_argument("--eval-points", type=int, default=None, help="eval.n_points")
    p.add_argument("--eval-views", type=int, default=None, help="eval.n_views")
    p.add_argument("--preset", default="replica", help="the sweep's preset (replica: "
                   "Co-SLAM's budget; tiny: a smoke check of this script)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="extra config overrides for every run (repeatable)")
    p.add_argument("--coslam-extract", action="store_true",
                   help="run nothing new: re-mesh every finished run with Co-SLAM's extraction "
                   "(whole bound, |sdf| < 3 truncations) into a copy, WORK-coslam-extract/, "
                   "evaluate it there under --protocol, and write the tables from the copy")
    p.add_argument("--results", type=Path, default=None, help="archive folder (default "
                   "benchmarks/results/thesis-<frames>-<device>)")
    p.add_argument("--archive", action="store_true", help="at the end, copy the finished "
                   "runs' results (no field, no mesh) and the tables to --results")
    p.add_argument("--restore", action="store_true", help="first, copy --results' runs "
                   "into the sweep folder (where it has no such run), so they are skipped")
    p.add_argument("--tables-only", action="store_true",
                   help="run nothing: write the tables from the runs finished so far")
    p.add_argument("--measure-mlp", action="store_true", help="run nothing else: time "
                   "both decoders' forward + backward on one mapping batch per architecture")
    p.add_argument("--measure", type=int, default=0, metavar="N",
                   help="run nothing else: time N frames of one replica-preset relu run "
                   "(CPU and wall seconds per frame) in WORK/measure")
    return p.parse_args(argv)


def _sequence(args: argparse.Namespace) -> Path:
    if args.frames == "all":
        return args.sequence
    return subset_sequence(args.sequence, args.work / f"seq-{_tag(args)}", args.frames).path


def _spec(args: argparse.Namespace, sequence: Path) -> SweepSpec:
    tag = _tag(args)
    workers = args.workers or (1 if args.device == "cuda" else available_cores())
    threads = args.threads or max(1, available_cores() // workers)
    overrides = [f"system.device={args.device}", f"system.threads={threads}"]
    if args.protocol:
        overrides.append(f"eval.protocol={args.protocol}")
    overrides += args.sets
    return SweepSpec(sequence, args.work / f"sweep-{tag}-{args.device}",
                     variants=parse_variants(variants_text(
                         args.seeds71, args.seeds61, args.only == "7.1",
                         args.device == "cuda" if args.wide is None else args.wide)),
                     preset=args.preset, overrides=tuple(overrides),
                     eval_points=args.eval_points, eval_views=args.eval_views, workers=workers)


def tables_markdown(spec: SweepSpec, command: str) -> str:
    """Table 7.1 and Table 6.1 from the sweep folder as it is now (missing runs marked)."""
    results = sweep_results(spec)
    first = replace(spec, variants=spec.variants[:len(TABLE_71)])
    labels71 = {r.variant for r in plan_sweep(first, 1)}
    rows71 = aggregate([r for r in results if r.variant in labels71])
    rows61 = aggregate(results)
    runs = plan_sweep(spec, 1)
    head = (f"`{command}`: preset `{spec.preset}`, {len(runs)} runs, overrides "
            f"{' '.join(spec.overrides)}; sequence {spec.sequence}.\n\n"
            f"Mean ± sample standard deviation over seeds. {IMPROVEMENT_NOTE} Variation ratio "
            "= 100 − Comp. ratio (the thesis never defines it; its figures equal that). "
            "Duration: wall time of one run with the sweep's parallel runs beside it. "
            "No thesis column: the thesis' numbers are not in this repository and no "
            "source of them was found.\n")
    return (f"{head}\n### Table 7.1 (reproduced)\n\n{markdown_report_table(rows71)}\n"
            f"### Table 6.1 (reproduced)\n\n{markdown_report_table(rows61)}")


def measure(args: argparse.Namespace, sequence: Path) -> int:
    """Time `--measure` frames of one relu run of the preset (CPU and wall clock)."""
    spec = _spec(args, sequence)
    run = plan_sweep(spec, spec.workers)[0]
    out = args.work / f"measure-{time.strftime('%H%M%S')}"
    marks: list[tuple[float, float]] = []

    def tick(_ev) -> None:  # type: ignore[no-untyped-def]
        marks.append((time.process_time(), time.perf_counter()))

    start = (time.process_time(), time.perf_counter())
    run_job(SlamJob(sequence, out, run.cfg, "slam", stop_after=args.measure), tick)
    frames = [(c - pc, w - pw) for (pc, pw), (c, w) in zip([start, *marks], marks)]
    if len(frames) < 2:
        print("need --measure 2 or more frames", file=sys.stderr)
        return 1
    rest = frames[1:]
    print(f"threads {run.cfg.system.threads}; frame 0 (incl. {run.cfg.mapping.first_iterations} "
          f"mapping iterations): {frames[0][0]:.1f} s CPU, {frames[0][1]:.1f} s wall; "
          f"frames 1-{len(rest)}: {sum(c for c, _ in rest) / len(rest):.2f} s CPU, "
          f"{sum(w for _, w in rest) / len(rest):.2f} s wall per frame")
    return 0


#: What a copied run needs for `slam mesh` and `slam eval` (the sweep's mesh is left behind).
RUN_STATE = ("manifest.json", "field.pt", "keyframes.npz", "poses.tum", "state.pt", "timing.json")


def coslam_extract(spec: SweepSpec, work: Path, protocol: str) -> SweepSpec:
    """Copy every finished run of `spec` into WORK-coslam-extract/ (same layout, the subset
    sequence linked), mesh it there with Co-SLAM's extraction and evaluate it under
    `protocol`; the study's own folders are not touched. Returns the spec of the copy."""
    import shutil

    from slamcore.workflows.evaluate import eval_config, evaluate_run
    from slamcore.workflows.mesh import mesh_run

    dst = work.with_name(work.name + "-coslam-extract")
    out = dst / Path(spec.out).name
    out.mkdir(parents=True, exist_ok=True)
    seq = dst / Path(spec.sequence).name
    if not seq.exists():
        seq.symlink_to(Path(spec.sequence).resolve(), target_is_directory=True)
    shutil.copy2(Path(spec.out) / "sweep.json", out / "sweep.json")
    cfg = eval_config([f"eval.protocol={protocol}"] if protocol else [])
    for run in plan_sweep(spec, 1):
        copy, done = out / run.run_dir.name, out / run.run_dir.name / ".coslam-extract-done"
        if done.exists() or not (run.run_dir / "metrics.json").is_file():
            continue
        copy.mkdir(exist_ok=True)
        for name in RUN_STATE:
            shutil.copy2(run.run_dir / name, copy / name)
        mesh_run(copy, extract="coslam")
        evaluate_run(copy, cfg)
        done.touch()
        print(f"{run.name}: Co-SLAM extraction evaluated in {copy}", file=sys.stderr)
    return replace(spec, sequence=seq, out=out)


def measure_mlp(args: argparse.Namespace) -> int:
    """CPU and wall ms of one forward + backward of both decoders on a mapping batch (2048
    rays x 43 samples), float32, for every Table 6.1 architecture: what a variant adds."""
    import torch

    from slamcore.config import decoder_preset
    from slamcore.field.decoders import color_decoder, sdf_decoder

    torch.set_num_threads(args.threads or 1)
    points = 2048 * 43
    variants = parse_variants(variants_text(1, 1, wide=True))
    for v in (v for v in variants if v.decoder not in SINGLE):
        cfg = decoder_preset(v.decoder, v.hidden, v.layers)
        sdf, colour = sdf_decoder(cfg, 32 + 48), color_decoder(cfg, 48)
        x, blob = torch.randn(points, 80, requires_grad=True), torch.randn(points, 48)

        def step() -> None:
            out = sdf(x)  # noqa: B023 - called inside this iteration only
            rgb = colour(torch.cat([blob, out[:, 1:]], 1))  # noqa: B023
            (out[:, 0].sum() + rgb.sum()).backward()

        step()
        n = 1 if cfg.sdf_hidden >= 256 else 3
        cpu, wall = time.process_time(), time.perf_counter()
        for _ in range(n):
            step()
        print(f"{v.decoder} h{cfg.sdf_hidden} layers {cfg.sdf_layers}/{cfg.color_layers}: "
              f"{(time.process_time() - cpu) / n * 1e3:.0f} ms CPU, "
              f"{(time.perf_counter() - wall) / n * 1e3:.0f} ms wall", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    command = "python benchmarks/thesis_tables.py " + " ".join(
        argv if argv is not None else sys.argv[1:])
    if args.measure_mlp:
        return measure_mlp(args)
    try:
        sequence = _sequence(args)
        if args.measure:
            return measure(args, sequence)
        spec = _spec(args, sequence)
        results = args.results or RESULTS / f"thesis-{_tag(args)}-{args.device}"
        if args.restore:
            _say("restored", restore_sweep(results, Path(spec.out)), results)
        failed = 0
        if args.coslam_extract:
            spec = coslam_extract(spec, args.work, args.protocol)
        elif not args.tables_only:
            start = time.perf_counter()
            result = run_sweep(spec)
            failed = len(result.failed)
            for entry in result.failed:
                print(f"FAILED {entry.name}: {entry.error}", file=sys.stderr)
            print(f"sweep {spec.out}: {time.perf_counter() - start:.0f} s", file=sys.stderr)
        text = tables_markdown(spec, command)
        suffix = "-coslam-extract" if args.coslam_extract else ""
        name = f"thesis_tables-{_tag(args)}-{args.device}{suffix}.md"
        path = atomic_write_text(args.work / name, text)
        print(text)
        print(f"wrote {path}", file=sys.stderr)
        if args.archive and not args.coslam_extract:
            _say("archived", archive_sweep(Path(spec.out), results), results)
            print(f"wrote {atomic_write_text(results / name, text)}", file=sys.stderr)
    except SlamError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 1 if failed else 0


def _tag(args: argparse.Namespace) -> str:
    return str(args.frames).replace(":", "_")


def _say(what: str, result: ArchiveResult, where: Path) -> None:
    left = f"; left out {', '.join(result.skipped)}" if result.skipped else ""
    print(f"{what} {len(result.runs)} runs ({where}){left}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
