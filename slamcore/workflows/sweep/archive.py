"""A sweep's results without its heavy state, so that a study outlasting one machine (or one
session's scratch disk) continues on the next: `archive_sweep` copies sweep.json and, of each
finished run, the small files that the report and the resume rule read; `restore_sweep`
copies them back into an empty or partial sweep folder.

A restored run counts as finished (its manifest says so and its metrics.json exists: the
sweep's resume rule), so `run_sweep` skips it and the report reads its figures; its field,
checkpoint and mesh are not archived, so it cannot be re-meshed. Runs that had not finished
are not archived: on the next machine they start again from frame 0.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

from slamcore.errors import RunFolderError
from slamcore.workflows.sweep.manifest import MANIFEST, run_finished

#: What a finished run keeps in an archive: its manifest (config, progress), its metrics
#: (with the protocol's detail), its timing and its trajectory.
RESULT_FILES = ("manifest.json", "metrics.json", "timing.json", "poses.tum")


@dataclass(frozen=True)
class ArchiveResult:
    runs: tuple[str, ...]  # the run folders copied
    skipped: tuple[str, ...]  # run folders left out (not finished, or already there)


def _copy_run(src: Path, dst: Path) -> None:
    dst.mkdir(parents=True, exist_ok=True)
    for name in RESULT_FILES:
        if (src / name).is_file():
            shutil.copy2(src / name, dst / name)


def _run_dirs(sweep_dir: Path) -> list[Path]:
    """Every run folder (one with a run manifest) of the sweep, whichever invocation made it
    (sweep.json lists only the last invocation's runs)."""
    if not (sweep_dir / MANIFEST).is_file():
        raise RunFolderError(f"{sweep_dir} is not a sweep folder (no {MANIFEST})")
    return sorted(d for d in sweep_dir.iterdir() if (d / RESULT_FILES[0]).is_file())


def archive_sweep(sweep_dir: Path, dest: Path) -> ArchiveResult:
    """Copy sweep.json and the result files of every finished run of `sweep_dir` to `dest`
    (same layout); an archived run is overwritten by its current files."""
    copied, skipped = [], []
    for run_dir in _run_dirs(sweep_dir):
        if not run_finished(run_dir):
            skipped.append(run_dir.name)
            continue
        _copy_run(run_dir, dest / run_dir.name)
        copied.append(run_dir.name)
    shutil.copy2(sweep_dir / MANIFEST, dest / MANIFEST)
    return ArchiveResult(tuple(copied), tuple(skipped))


def restore_sweep(src: Path, sweep_dir: Path) -> ArchiveResult:
    """Copy the archived runs of `src` into `sweep_dir` where that folder has no run of the
    same name yet (a run there, finished or partial, is left as it is); sweep.json too when
    `sweep_dir` has none."""
    copied, skipped = [], []
    sweep_dir.mkdir(parents=True, exist_ok=True)
    if not (sweep_dir / MANIFEST).is_file():
        shutil.copy2(src / MANIFEST, sweep_dir / MANIFEST)
    for run_dir in _run_dirs(src):
        if not run_dir.is_dir():
            continue
        target = sweep_dir / run_dir.name
        if target.exists():
            skipped.append(run_dir.name)
            continue
        _copy_run(run_dir, target)
        copied.append(run_dir.name)
    return ArchiveResult(tuple(copied), tuple(skipped))
