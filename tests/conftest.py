"""Shared fixtures: small prepared sequences made by the project's own generator."""

from __future__ import annotations

from pathlib import Path

import pytest

from slamcore.workflows.prepare.prepare import PrepareOptions, prepare

#: The data shared beside the checkout (DESIGN.md section 8), read-only.
DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


@pytest.fixture(scope="session")
def tiny_sequence(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 12-frame 80x60 noise-free warehouse sequence with GT poses and mesh."""
    out = tmp_path_factory.mktemp("seq") / "warehouse"
    prepare("synthetic", out, options=PrepareOptions(frames="12", resize="80x60",
                                                     scene="warehouse", seed=0))
    return out


def shared_data(name: str) -> Path:
    """A folder of ../shared/data, or skip the test when it is absent."""
    path = DATA / name
    if not path.is_dir():
        pytest.skip(f"{path} is not present")
    return path
