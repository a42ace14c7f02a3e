"""Tell a raw dataset's kind from its layout (`slam prepare PATH` without --kind)."""

from __future__ import annotations

from pathlib import Path

from slamcore.data.parsers import PARSERS
from slamcore.errors import DataError


def _matches(path: Path) -> list[str]:
    return [kind for kind, (test, _) in PARSERS.items() if test(path)]


def _children(path: Path) -> list[Path]:
    return sorted(p for p in path.iterdir() if p.is_dir() and not p.name.startswith("."))


def locate(path: Path, kind: str | None = None) -> tuple[str, Path]:
    """(kind, dataset root) of `path`: the folder itself, or its only sub-folder that holds a
    dataset (a Replica download's `office0/` beside its mesh, for example)."""
    path = Path(path)
    if not path.exists():
        raise DataError(f"dataset folder {path} does not exist")
    if not path.is_dir():
        raise DataError(f"dataset path {path} is not a folder")
    if kind is not None and kind not in PARSERS:
        raise DataError(f"unknown dataset kind '{kind}' (valid: {', '.join(PARSERS)})")
    here = _matches(path)
    if kind in here or (kind is None and here):
        return kind or here[0], path
    found = [(k, c) for c in _children(path) for k in _matches(c)[:1] if kind in (None, k)]
    if len(found) == 1:
        return found[0]
    if len(found) > 1:
        names = ", ".join(c.name for _, c in found)
        raise DataError(f"{path} holds several datasets ({names}); prepare one of them")
    if kind is not None:
        return kind, path  # let the parser say what is missing
    raise DataError(
        f"cannot tell the dataset kind of {path}: expected rgb.txt + depth.txt (tum), "
        "results/ + traj.txt (replica), color/ depth/ pose/ intrinsic/ (scannet), "
        "frame-*.color.png (sevenscenes) or rgb/ + depth/ (folder); pass --kind")
