"""Reading ahead (slamcore/data/prefetch.py): the same frames as `Sequence.frame`, in any
order, and a frame that cannot be read fails when it is asked for, not before."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from slamcore.data.prefetch import FramePrefetcher
from slamcore.data.sequence import Sequence
from slamcore.errors import SlamError


def _same(a: object, b: object) -> None:
    for key in ("index", "timestamp"):
        assert getattr(a, key) == getattr(b, key)
    np.testing.assert_array_equal(a.rgb, b.rgb)  # type: ignore[attr-defined]
    np.testing.assert_array_equal(a.depth, b.depth)  # type: ignore[attr-defined]


def test_the_frames_are_those_of_the_sequence_in_order_and_after_a_jump(
        tiny_sequence: Path) -> None:
    seq = Sequence(tiny_sequence)
    order = [0, 1, 2, 4, 5, 1]  # a live clock skips frames; a resume starts anywhere
    with FramePrefetcher(seq) as frames:
        for i in order:
            _same(frames.frame(i), seq.frame(i))


def test_an_unreadable_frame_fails_only_when_asked_for(tiny_sequence: Path,
                                                       tmp_path: Path) -> None:
    broken = tmp_path / "seq"
    shutil.copytree(tiny_sequence, broken)
    (broken / "depth" / "000002.png").write_bytes(b"not a png")
    seq = Sequence(broken)
    with FramePrefetcher(seq) as frames:
        _same(frames.frame(0), seq.frame(0))
        _same(frames.frame(1), seq.frame(1))  # frame 2 is being read, and fails, meanwhile
        with pytest.raises(SlamError, match="000002.png"):
            frames.frame(2)
        _same(frames.frame(3), seq.frame(3))


@pytest.mark.slow
def test_the_wait_for_a_frame_counts_in_the_frame_rate(tiny_sequence: Path, tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    import time

    from slamcore.config import build_config
    from slamcore.workflows.run.slam import SlamJob, run_job

    slow = 0.3
    read = Sequence.frame

    def slow_frame(self: Sequence, i: int) -> object:
        time.sleep(slow)  # a slow disk: reading ahead cannot hide all of it
        return read(self, i)

    monkeypatch.setattr(Sequence, "frame", slow_frame)
    cfg = build_config("tiny", overrides=["system.threads=1", "mapping.final_iterations=0"])
    summary = run_job(SlamJob(tiny_sequence, tmp_path / "run", cfg, "slam"))
    # a frame is processed in well under `slow` here, so each one waits for its read; had the
    # frame's clock started after the read, the duration would be a fraction of this
    assert summary.frames >= 5
    assert summary.duration_s >= 0.9 * slow * summary.frames
