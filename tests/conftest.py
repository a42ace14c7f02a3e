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


#: The bundled sample sequence (40 frames, 320x240, 30 Hz).
SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"


def record_sample(path: Path, paced: bool) -> Path:
    """A real RealSense recording (librealsense's software device and recorder) of the
    bundled sample's frames; skips the test where pyrealsense2 is not installed."""
    pytest.importorskip("pyrealsense2")
    from slamcore.data.realsense.recorder import write_recording
    from slamcore.data.sequence import Sequence

    seq = Sequence(SAMPLE)
    return write_recording(path, seq, seq.intrinsics, seq.meta.depth_scale, paced=paced)


@pytest.fixture(scope="session")
def sample_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The sample as a RealSense recording written as fast as possible (for playback that
    takes every frame)."""
    return record_sample(tmp_path_factory.mktemp("realsense") / "sample.db3", paced=False)


@pytest.fixture(scope="session")
def paced_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The sample recorded at its 30 Hz (a real-time playback runs at that rate)."""
    return record_sample(tmp_path_factory.mktemp("realsense") / "paced.db3", paced=True)
