"""A real `slam run` at one thread, SIGKILLed in each phase (the first frame's mapping, the
frame loop, the final refinement, and the smoothing and final writes after its last
iteration) and run again until it finishes, ends with the very poses.tum an uninterrupted
run writes, in the presets a user runs (issue 32)."""

from __future__ import annotations

import re
import signal
import sys
from pathlib import Path

import pytest

from tests.cli.slam_subprocess import slam, start

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="SIGKILL")

#: Offline: every frame (a live pace drops frames by the clock). The refinement is shortened so that the test stays in minutes; it saves a part-way
#: checkpoint every 0.2 s, so a kill inside it resumes from one.
SETS = ["--set", "system.threads=1", "--set", "realtime.offline=true",
        "--set", "mapping.final_iterations=60",
        "--set", "system.refine_checkpoint_s=0.2"]
LINE = re.compile(r"^(first frame|run|refine) (\d+)/(\d+)")


def _kill_when(args: list[str], stage: str, share: float) -> tuple[int, str]:
    """Start `slam ARGS`, SIGKILL it once a `stage` progress line reaches `share` of its
    total; (return code, stderr read)."""
    proc = start(*args)
    seen = []
    try:
        assert proc.stderr is not None
        for line in proc.stderr:
            seen.append(line)
            m = LINE.match(line.strip())
            if m and m[1] == stage and int(m[2]) >= share * int(m[3]):
                proc.send_signal(signal.SIGKILL)
                break
        proc.wait(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, "".join(seen)


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["realtime", "realtime-tum", "quick", "tiny"])
def test_a_run_killed_in_every_phase_ends_as_an_uninterrupted_one(
        preset: str, tiny_sequence: Path, tmp_path: Path) -> None:
    common = ["run", str(tiny_sequence), "--preset", preset, "--seed", "0", *SETS]
    ref = slam(*common, "-o", tmp_path / "ref")
    assert ref.returncode == 0, ref.stderr
    run = tmp_path / "killed"
    args = [*common, "-o", str(run)]
    for stage, share in (("first frame", 0.5), ("run", 0.5), ("refine", 0.5),
                         ("refine", 1.0)):  # the last: smoothing and final writes
        rc, err = _kill_when(args, stage, share)
        assert rc in (-signal.SIGKILL, 0), err  # 0: it finished before the signal landed
    done = slam(*args)
    assert done.returncode == 0, done.stderr
    assert (run / "poses.tum").read_bytes() == (tmp_path / "ref" / "poses.tum").read_bytes()
