"""Where runs live by default: ./slam-out/<sequence>/<preset>-<decoder>[-h..][-l..], so a
run with other settings gets its own folder instead of being refused by the resume check."""

from __future__ import annotations

from pathlib import Path

from slamcore.config import SlamConfig, run_label
from slamcore.errors import RunFolderError


def default_run_dir(sequence: Path, cfg: SlamConfig | None = None) -> Path:
    """./slam-out/<sequence name>/<preset>-<decoder>[-h<hidden>][-l<layers>] for a config
    (`run_label`'s "run" layout), so runs with other settings get their own folder (the
    sequence folder is often called `sequence`: then its parent names it);
    ./slam-out/<sequence name>/run without one."""
    name = sequence.resolve().name
    if name == "sequence":
        name = sequence.resolve().parent.name
    return Path("slam-out") / name / (run_label(cfg.field.decoder, preset=cfg.preset) if cfg is not None
                                      else "run")


def find_run_dir(sequence: Path) -> Path:
    """The one run folder under ./slam-out/<sequence name>/ (what `slam track` uses without
    -o); `RunFolderError` when there is none or several."""
    parent = default_run_dir(sequence).parent
    runs = sorted(p for p in parent.glob("*") if (p / "manifest.json").is_file())
    if len(runs) == 1:
        return runs[0]
    if not runs:
        raise RunFolderError(f"no run folder under {parent}: run `slam map` first, or give "
                             "the run folder with -o")
    raise RunFolderError(f"several run folders under {parent} ({', '.join(p.name for p in runs)})"
                         ": choose one with -o")
