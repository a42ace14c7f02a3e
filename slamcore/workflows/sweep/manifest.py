"""sweep.json, the record of a sweep folder (the grid, the code version, each run's status,
the shared settings), and the resume rules read from it and from the run folders: a run
whose folder holds another sequence or other settings, or a sweep folder made for another
sequence or with other shared settings, is refused with the differing keys named.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
from dataclasses import dataclass
from pathlib import Path

from slamcore import __version__
from slamcore.checkpoint import Manifest, RunFolder
from slamcore.config import to_dict
from slamcore.errors import ConfigError, RunFolderError
from slamcore.utils.atomic import atomic_write_text
from slamcore.workflows.sweep.plan import (
    SweepRun,
    SweepSpec,
    config_differences,
    settings_config,
)

MANIFEST = "sweep.json"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class CodeVersion:
    package: str
    git_commit: str | None
    git_dirty: bool | None


@dataclass
class RunEntry:
    """One run's line in sweep.json. status: pending | skipped | done | failed."""

    name: str
    variant: str
    decoder: str
    hidden: int
    layers: int | None
    seed: int
    folder: str
    status: str = "pending"
    error: str = ""
    wall_s: float = 0.0
    stages: tuple[str, ...] = ()
    device: str = ""


@dataclass
class SweepManifest:
    """sweep.json."""

    sequence: str
    preset: str
    decoders: tuple[str, ...]
    hidden: tuple[int, ...]
    layers: tuple[int, ...]
    seeds: int
    overrides: tuple[str, ...]
    backend: str
    workers: int
    threads_per_worker: int
    code_version: CodeVersion
    runs: list[RunEntry]
    report: tuple[str, ...] = ()
    format_version: int = FORMAT_VERSION
    variants: tuple[str, ...] = ()  # the run folders' variant labels, in order
    color_hidden: int | None = None
    color_layers: int | None = None
    fingerprint: str = ""  # of the sequence (Sequence.fingerprint)
    settings: dict | None = None  # type: ignore[type-arg]  # to_dict(settings_config(spec))


def code_version() -> CodeVersion:
    """The package version and, in a git checkout, its commit and whether it has edits."""
    root = Path(__file__).resolve().parents[3]
    if not (root / ".git").exists():
        return CodeVersion(__version__, None, None)
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], check=True,
                                capture_output=True, text=True, timeout=10).stdout.strip()
        status = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                 "--untracked-files=no"], check=True, capture_output=True,
                                text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return CodeVersion(__version__, None, None)
    return CodeVersion(__version__, commit, bool(status.strip()))


def check_existing(run: SweepRun, fingerprint: str) -> bool:
    """Whether the run is complete (metrics.json); raise when its folder holds another
    sequence or other settings."""
    folder = RunFolder(run.run_dir)
    if not folder.exists():
        return False
    manifest = folder.read_manifest()
    if manifest.fingerprint != fingerprint:
        raise RunFolderError(f"sweep run folder {run.run_dir} was made from another sequence "
                             f"({manifest.sequence}); use a new sweep folder (-o)")
    diffs = config_differences(manifest.config, to_dict(run.cfg))
    if diffs:
        raise ConfigError(f"sweep run folder {run.run_dir} was made with other settings "
                          f"({', '.join(diffs[:6])}); rerun the sweep with the same options "
                          "or use a new sweep folder (-o)")
    return _done(folder, manifest)


def _done(folder: RunFolder, manifest: Manifest) -> bool:
    return folder.metrics_path.is_file() and manifest.progress.finished


def run_finished(run_dir: Path) -> bool:
    """The resume rule: a run folder whose manifest says finished and that has metrics.json
    is skipped by the sweep."""
    folder = RunFolder(run_dir)
    return folder.exists() and _done(folder, folder.read_manifest())


def read_sweep_json(out: Path) -> dict | None:  # type: ignore[type-arg]
    path = out / MANIFEST
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"{path} is not readable sweep JSON ({exc}); use a new sweep "
                             "folder (-o) or remove it") from None
    if not isinstance(data, dict):
        raise RunFolderError(f"{path} is not a sweep manifest; use a new sweep folder (-o)")
    return data


def check_sweep_folder(spec: SweepSpec, fingerprint: str) -> None:
    """Refuse a sweep folder whose sweep.json was written for another sequence or with other
    shared settings, naming the differing keys (`RESUMABLE_KEYS` may change)."""
    old = read_sweep_json(Path(spec.out))
    if old is None:
        return
    where = Path(spec.out) / MANIFEST
    if old.get("fingerprint") and old["fingerprint"] != fingerprint:
        raise RunFolderError(f"sweep folder {spec.out} was made from another sequence "
                             f"({old.get('sequence')}, see {where}); use a new sweep folder (-o)")
    if isinstance(old.get("settings"), dict):
        diffs = config_differences(old["settings"], to_dict(settings_config(spec)))
        if diffs:
            raise ConfigError(f"sweep folder {spec.out} was made with other settings: "
                              f"{', '.join(diffs)} differ (see {where}); rerun with the same "
                              "preset and --set options or use a new sweep folder (-o)")


def entry_of(run: SweepRun, out: Path) -> RunEntry:
    return RunEntry(run.name, run.variant, run.decoder, run.hidden, run.layers, run.seed,
                    str(run.run_dir.relative_to(out)))


def device_of(run_dir: Path) -> str:
    folder = RunFolder(run_dir)
    return folder.read_manifest().device if folder.exists() else ""


def write_manifest(out: Path, manifest: SweepManifest) -> Path:
    text = json.dumps(dataclasses.asdict(manifest), indent=2)
    return atomic_write_text(out / MANIFEST, text + "\n")


def statuses(out: Path) -> dict[str, tuple[str, str]]:
    """Run name -> (status, error) as sweep.json last recorded them."""
    data = read_sweep_json(out) or {}
    return {r["name"]: (r.get("status", ""), r.get("error", ""))
            for r in data.get("runs", []) if isinstance(r, dict) and "name" in r}
