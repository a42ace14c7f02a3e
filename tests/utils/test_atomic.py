"""Atomic writes: nothing torn on failure, usual permissions, clear errors."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from slamcore.errors import SlamError
from slamcore.utils.atomic import atomic_directory, atomic_write, atomic_write_text


def test_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = atomic_write_text(tmp_path / "a.txt", "old")

    def broken(p: Path) -> None:
        p.write_text("half")
        raise RuntimeError("killed")

    with pytest.raises(RuntimeError):
        atomic_write(target, broken)
    assert target.read_text() == "old"
    assert sorted(os.listdir(tmp_path)) == ["a.txt"]


def test_written_files_get_umask_permissions(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        path = atomic_write_text(tmp_path / "m.json", "{}")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o644


def test_unwritable_parent_is_a_slam_error(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(SlamError, match="cannot create output folder"):
        atomic_write_text(blocker / "sub" / "a.txt", "x")


def test_atomic_directory_replaces_whole_or_not_at_all(tmp_path: Path) -> None:
    out = tmp_path / "seq"
    with atomic_directory(out) as tmp:
        (tmp / "one").write_text("1")
    with pytest.raises(ValueError), atomic_directory(out) as tmp:
        (tmp / "two").write_text("2")
        raise ValueError("stop")
    assert sorted(os.listdir(out)) == ["one"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seq"]
