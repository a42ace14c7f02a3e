"""Two preparations of one recording are the same bytes, so the run-to-run spread of a
multi-threaded run (docs/results/long-sequences.md "Run-to-run spread") is the whole spread
between two preparations too."""

from __future__ import annotations

from pathlib import Path

from slamcore.workflows.prepare.prepare import prepare
from slamcore.workflows.prepare.sources import PrepareOptions
from tests.conftest import shared_data


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def test_preparing_a_tum_recording_twice_gives_the_same_bytes(tmp_path: Path) -> None:
    source = shared_data("tum_fr1_xyz_37")
    options = PrepareOptions(resize="320x240", frames="0:12")
    for name in ("a", "b"):
        prepare(source, tmp_path / name, options=options)
    a, b = _files(tmp_path / "a"), _files(tmp_path / "b")
    assert len(a) > 20 and a.keys() == b.keys()
    assert [name for name in a if a[name] != b[name]] == []
