"""`slam sweep`: the decoder ablation study. Every cell of decoders x hidden x layers x seeds
is run (`slam run`), meshed and evaluated in its own run folder under SWEEP_DIR, then the
thesis' table and charts are written (report.py).

SWEEP_DIR holds sweep.json (the grid, the code version, each run's status: manifest.py),
one folder per run (plan.SweepRun.name), report.md, report.csv and eval's comparison files.

Resuming: a run whose metrics.json exists is skipped; a partly run folder is resumed by
`run_job` (from its last checkpoint), a finished one without mesh or metrics only gets the
missing stages. A sweep folder whose sweep.json records other shared settings (preset,
--set overrides, evaluation settings: `plan.settings_config`) or another sequence, or
an existing run folder made with other settings, stops the sweep before anything runs, with
the differing config keys named. The list of variants may change between invocations (add
variants or seeds to a study); the report covers the variants of the current invocation.
`report_sweep` rewrites the report from the folders as they are, running nothing.

Reproducibility: a run's numbers depend on its config (seed included) and on
`system.threads` (recorded in each run's manifest and in sweep.json). With one thread per
run, on CPU, a rerun, a resumed run, a process-pool run and a Ray run all give bit-identical
files (tests/workflows/test_sweep.py). With more threads, CPU kernels reduce in a varying
order: two identical runs then differ in the last bits (measured: up to 1e-8 m in the poses
after 12 frames of the tiny preset), which tracking may amplify over long sequences. For
bit-identical sweeps use `--workers <cores>` (one thread each) or `--set system.threads=1`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from slamcore.config import DecoderChoice, to_dict
from slamcore.data.sequence import Sequence
from slamcore.errors import RunFolderError
from slamcore.eval.report import read_headline
from slamcore.utils.runtime import available_cores, resolve_device
from slamcore.workflows.progress import ProgressCallback, ProgressEvent, no_progress
from slamcore.workflows.sweep.execute import (
    RunOutcome,
    RunTask,
    run_inline,
    run_pool,
    run_ray,
)
from slamcore.workflows.sweep.manifest import (
    MANIFEST,
    CodeVersion,
    RunEntry,
    SweepManifest,
    check_existing,
    check_sweep_folder,
    code_version,
    device_of,
    entry_of,
    read_sweep_json,
    statuses,
    write_manifest,
)
from slamcore.workflows.sweep.plan import (
    BASELINE,
    SweepRun,
    SweepSpec,
    Variant,
    check_spec,
    default_workers,
    plan_sweep,
    run_config,
    settings_config,
    threads_per_worker,
)
from slamcore.workflows.sweep.report import (
    IMPROVEMENT_NOTE,
    RunResult,
    SweepReport,
    write_report,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SweepResult:
    sweep_dir: Path
    manifest: SweepManifest
    report: SweepReport
    written: tuple[Path, ...]

    @property
    def failed(self) -> list[RunEntry]:
        return [r for r in self.manifest.runs if r.status == "failed"]


def _layers_label(run: SweepRun) -> str:
    d = run.cfg.field.decoder
    if d.sdf_layers == d.color_layers:
        return str(d.sdf_layers)
    return f"{d.sdf_layers}/{d.color_layers}"


def _result(run: SweepRun, entry: RunEntry, baseline: str) -> RunResult:
    metrics = run.run_dir / "metrics.json"
    ok = entry.status in ("done", "skipped") and metrics.is_file()
    status = entry.status if entry.status in ("failed", "done", "skipped") else "not run"
    return RunResult(run.name, run.variant, baseline, run.decoder, run.hidden,
                     _layers_label(run), run.seed, read_headline(metrics) if ok else None,
                     status, entry.error)


def _baseline_label(spec: SweepSpec, run: SweepRun) -> str:
    """The row a run is compared against: `relu` of the same width and depth in a grid;
    `relu` at its own width and depth (Co-SLAM's decoder) in an explicit variant list."""
    if not spec.variants:
        return run.label(BASELINE)
    baseline = DecoderChoice(BASELINE)
    return SweepRun(baseline, 0, run_config(spec, Variant(baseline), 0, 0), Path()).variant


def _seeds_text(spec: SweepSpec) -> str:
    if spec.variants:
        return "seeds 0.. per variant (`sN` items of the list, else " + (
            f"{spec.seeds})" if spec.seeds > 1 else "1)")
    return "seed 0" if spec.seeds == 1 else f"seeds 0-{spec.seeds - 1}"


@dataclass(frozen=True)
class _Setup:
    """How the runs were executed, for the report's preamble."""

    workers: int
    backend: str
    threads: int
    code: CodeVersion
    devices: tuple[str, ...]


def _preamble(spec: SweepSpec, setup: _Setup, runs: list[RunEntry]) -> str:
    code = setup.code
    git = (f", git {code.git_commit[:12]}{' (with local edits)' if code.git_dirty else ''}"
           if code.git_commit else "")
    failed = sum(r.status == "failed" for r in runs)
    return "\n".join([
        f"# Decoder sweep on {Path(spec.sequence).resolve().name}", "",
        f"Preset `{spec.preset}`, {_seeds_text(spec)}, {len(runs)} runs"
        f"{f' ({failed} failed)' if failed else ''}; slam {code.package}{git}.",
        f"Device: {'; '.join(setup.devices) or 'unknown'}; {setup.workers} {setup.backend} "
        f"workers x {setup.threads} threads (durations are wall times with "
        "that many runs in parallel).",
        f"Overrides: {' '.join(spec.overrides) or 'none'}.", "",
        f"Mean ± sample standard deviation over seeds. {IMPROVEMENT_NOTE} Variation ratio "
        "= 100 − Comp. ratio (the thesis never defines it; its figures equal that). Lower is "
        "better except Comp. ratio; the best mean per column is in bold.",
    ])


def _dispatch(spec: SweepSpec, tasks: list[RunTask], workers: int, threads: int, cores: int,
              on_done) -> None:  # type: ignore[no-untyped-def]
    if not tasks:
        return
    if spec.backend == "ray":
        run_ray(tasks, threads, spec.ray_address, cores, on_done)
    elif workers == 1 or len(tasks) == 1:
        run_inline(tasks, on_done)
    else:
        run_pool(tasks, workers, on_done)


def _workers_and_threads(spec: SweepSpec, cores: int) -> tuple[int, int]:
    device = settings_config(spec).system.device
    workers = spec.workers or default_workers(cores, resolve_device(device).type != "cpu")
    return workers, threads_per_worker(cores, workers)


def run_sweep(spec: SweepSpec, progress: ProgressCallback = no_progress) -> SweepResult:
    """Run (or resume) every cell of the grid, then write the report; see the module doc."""
    check_spec(spec)
    out = Path(spec.out)
    fingerprint = Sequence(spec.sequence).fingerprint()
    check_sweep_folder(spec, fingerprint)
    cores = available_cores()
    workers, threads = _workers_and_threads(spec, cores)
    runs = plan_sweep(spec, threads)
    threads = runs[0].cfg.system.threads  # a --set system.threads=N wins
    live = runs[0].cfg.realtime
    if live.enabled and not live.offline:
        log.warning("realtime mode drops the frames a run is too slow for, so results depend "
                    "on the machine's load; --set realtime.offline=true processes every frame")
    entries = {r.name: entry_of(r, out) for r in runs}
    for run in runs:
        if check_existing(run, fingerprint):
            entries[run.name].status = "skipped"
    manifest = SweepManifest(str(Path(spec.sequence).resolve()), spec.preset, spec.decoders,
                             spec.hidden, spec.layers, spec.seeds, spec.overrides, spec.backend,
                             workers, threads, code_version(), list(entries.values()),
                             variants=tuple(dict.fromkeys(r.variant for r in runs)),
                             color_hidden=spec.color_hidden, color_layers=spec.color_layers,
                             fingerprint=fingerprint, settings=to_dict(settings_config(spec)))
    write_manifest(out, manifest)
    tasks = [RunTask(r.name, Path(spec.sequence), r.run_dir, r.cfg) for r in runs
             if entries[r.name].status != "skipped"]
    log.info("sweep %s: %d runs, %d to do, %d workers x %d threads (%s)", out, len(runs),
             len(tasks), workers, threads, spec.backend)
    done = [len(runs) - len(tasks)]
    progress(ProgressEvent("sweep", done[0], len(runs), message=f"{done[0]} already finished"))

    def on_done(outcome: RunOutcome) -> None:
        entry = entries[outcome.name]
        entry.status, entry.error, entry.wall_s = outcome.status, outcome.error, outcome.wall_s
        entry.stages = outcome.stages
        write_manifest(out, manifest)
        done[0] += 1
        progress(ProgressEvent("sweep", done[0], len(runs), message=f"{outcome.name}: "
                               f"{outcome.status}"))

    _dispatch(spec, tasks, workers, threads, cores, on_done)
    return _finish(spec, out, runs, manifest)


def _finish(spec: SweepSpec, out: Path, runs: list[SweepRun], manifest: SweepManifest
            ) -> SweepResult:
    entries = {e.name: e for e in manifest.runs}
    for run in runs:
        entries[run.name].device = device_of(run.run_dir)
    results = [_result(r, entries[r.name], _baseline_label(spec, r)) for r in runs]
    setup = _Setup(manifest.workers, manifest.backend, manifest.threads_per_worker,
                   manifest.code_version, tuple(sorted({r.device for r in manifest.runs
                                                        if r.device})))
    report = write_report(out, results, _preamble(spec, setup, manifest.runs))
    manifest.report = tuple(str(p.relative_to(out)) for p in report.written)
    path = write_manifest(out, manifest)
    return SweepResult(out, manifest, report, (path, *report.written))


def _current_entries(spec: SweepSpec) -> tuple[list[SweepRun], list[RunEntry]]:
    """Every planned run of `spec` as its folder holds it now: done when its metrics.json
    exists, else the status sweep.json last recorded (failed, with its error) or "not run"."""
    out = Path(spec.out)
    recorded = statuses(out)
    runs = plan_sweep(spec, threads_per_worker(available_cores(), 1))
    entries = []
    for run in runs:
        entry = entry_of(run, out)
        done = (run.run_dir / "metrics.json").is_file()
        status, error = ("done", "") if done else recorded.get(run.name, ("", ""))
        entry.status = status if status == "failed" or done else "not run"
        entry.error, entry.device = error, device_of(run.run_dir)
        entries.append(entry)
    return runs, entries


def sweep_results(spec: SweepSpec) -> list[RunResult]:
    """Every planned run's identity and metrics (None where missing), running nothing and
    writing nothing: safe while another process runs the sweep."""
    check_spec(spec)
    check_sweep_folder(spec, Sequence(spec.sequence).fingerprint())
    runs, entries = _current_entries(spec)
    return [_result(r, e, _baseline_label(spec, r)) for r, e in zip(runs, entries)]


def report_sweep(spec: SweepSpec) -> SweepReport:
    """Rewrite report.md, report.csv and the charts from the runs finished so far (missing
    ones marked), running nothing; sweep.json is left alone (a sweep may be running)."""
    check_spec(spec)
    out = Path(spec.out)
    old = read_sweep_json(out)
    if old is None:
        raise RunFolderError(f"{out} holds no {MANIFEST}: no sweep was started there")
    check_sweep_folder(spec, Sequence(spec.sequence).fingerprint())
    runs, entries = _current_entries(spec)
    code = CodeVersion(**old["code_version"]) if isinstance(old.get("code_version"), dict) \
        else code_version()
    setup = _Setup(int(old.get("workers", 0)), str(old.get("backend", spec.backend)),
                   int(old.get("threads_per_worker", 0)), code,
                   tuple(sorted({e.device for e in entries if e.device})))
    results = [_result(r, e, _baseline_label(spec, r)) for r, e in zip(runs, entries)]
    return write_report(out, results, _preamble(spec, setup, entries))
