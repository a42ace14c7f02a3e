"""What a newcomer sees, through a real `slam` process (stdout and stderr are pipes, not a
terminal): literal brackets, plain progress lines per phase, labelled ATEs, the default run
folder per preset and decoder, a finished run left alone, Ctrl-C saving and resuming."""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path

import pytest
import torch

from slamcore.config import build_config
from slamcore.workflows.run.slam import SlamJob, run_job
from tests.cli.slam_subprocess import read_until, slam, start


def _flat(text: str) -> str:
    return " ".join(text.split())


@pytest.mark.slow
def test_user_paths_with_brackets_are_printed_verbatim(tmp_path: Path) -> None:
    out = tmp_path / "seq[v1]"
    made = slam("prepare", "synthetic", "--frames", "3", "--resize", "80x60", "-o", str(out))
    assert made.returncode == 0, made.stderr
    assert f"wrote {out / 'sequence.json'}" in made.stdout
    assert f"sequence {out}:" in made.stdout
    missing = slam("prepare", str(tmp_path / "office[cm]"))
    assert missing.returncode == 1
    assert "office[cm]" in _flat(missing.stderr)


@pytest.mark.slow
def test_run_phases_ates_default_folder_and_a_finished_run(tiny_sequence: Path,
                                                          tmp_path: Path) -> None:
    args = ("run", str(tiny_sequence), "--preset", "tiny", "--set",
            "mapping.final_iterations=20", "--set", "smoothing.enabled=true")
    first = slam(*args, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    run = tmp_path / "slam-out" / "warehouse" / "tiny-relu"
    assert (run / "manifest.json").is_file()
    err = first.stderr
    # one plain line per phase (stderr is not a terminal): kernels, first frame, frames, refine
    assert "kernels 1/1" in err
    assert "first frame 30/30" in err
    assert "run 12/12" in err and "saved 12" in err
    assert "refine 20/20" in err
    assert "ATE so far" in err  # the bar's running ATE says what it is
    out = _flat(first.stdout)
    assert "cm before the final refinement (after the last frame)" in out
    assert "cm after the final refinement, before the smoothing" in out
    assert "cm after the smoothing" in out
    assert "trajectory smoothed: camera centres moved by at most" in out
    # a finished run: reported, nothing rewritten
    stamps = {p.name: p.stat().st_mtime_ns for p in run.iterdir()}
    again = slam(*args, cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert "is complete (12 frames" in _flat(again.stdout)
    assert "nothing to do; --force runs it again" in _flat(again.stdout)
    assert "wrote" not in again.stdout
    assert {p.name: p.stat().st_mtime_ns for p in run.iterdir()} == stamps
    # another decoder gets its own default folder instead of being refused
    other = slam("run", str(tiny_sequence), "--preset", "tiny", "--decoder", "swish-selu-mish",
                 "--hidden", "8", cwd=tmp_path)
    assert other.returncode == 0, other.stderr
    assert (tmp_path / "slam-out" / "warehouse" / "tiny-swish-selu-mish-h8").is_dir()


@pytest.mark.slow
def test_eval_table_keeps_units_and_reports_its_phases(tiny_sequence: Path,
                                                       tmp_path: Path) -> None:
    run = tmp_path / "run"
    assert slam("run", str(tiny_sequence), "--preset", "tiny", "-o", str(run)).returncode == 0
    assert slam("mesh", str(run), "--voxel", "0.25").returncode == 0
    result = slam("eval", str(run), "--views", "0", "--points", "2000", "--cull", "none")
    assert result.returncode == 0, result.stderr
    assert "ATE [cm]" in result.stdout and "[cm]" in result.stdout.replace("ATE [cm]", "")
    assert "eval 6/6" in result.stderr
    for phase in ("culling the meshes", "accuracy and completion", "depth L1"):
        assert phase in result.stderr


@pytest.mark.slow
@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT")
def test_ctrl_c_saves_every_frame_done_and_says_how_to_resume(tiny_sequence: Path,
                                                               tmp_path: Path) -> None:
    run = tmp_path / "run"
    args = ["run", str(tiny_sequence), "--preset", "tiny", "-o", str(run),
            "--set", "tracking.iterations=60", "--set", "system.threads=1"]
    proc = start(*args)
    try:
        read_until(proc, "run 3/12", timeout=240)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "Ctrl-C: stopping after this frame and saving a checkpoint" in _flat(err)
    text = _flat(out)
    assert "stopped after" in text and "run the same command again to resume" in text
    saved = int(text.split("stopped after ")[1].split()[0])
    assert 3 <= saved < 12
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["progress"]["last_frame"] == saved - 1  # nothing done was lost
    resumed = slam(*args)
    assert resumed.returncode == 0, resumed.stderr
    assert f"resuming at frame {saved}" in resumed.stderr
    assert "finished: 12 frames" in _flat(resumed.stdout)


def _signal_at(args: list[str], needle: str, sig: signal.Signals, after: str = ""
               ) -> tuple[int, str, str]:
    """Run `slam ARGS`, send `sig` once `needle` appears on stderr (after `after`); rc,
    stdout, stderr."""
    proc = start(*args)
    try:
        seen = read_until(proc, needle, timeout=240, after=after)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, out, seen + err


def _refine_saved(err: str) -> list[int]:
    """The `saved N` of each plain `refine` progress line."""
    return [int(line.split("saved ")[1].split()[0]) for line in err.splitlines()
            if line.startswith("refine ") and "saved " in line]


@pytest.mark.slow
@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT")
def test_ctrl_c_and_kill_during_the_refinement_resume_at_its_checkpoint(
        tiny_sequence: Path, tmp_path: Path) -> None:
    sets = ["--set", "system.threads=1", "--set", "mapping.final_iterations=100",
            "--set", "system.refine_checkpoint_s=0"]  # refine.pt after every iteration
    run = tmp_path / "run"
    args = ["run", str(tiny_sequence), "--preset", "tiny", "-o", str(run), *sets]
    # Ctrl-C: the refinement stops after the current iteration and saves it
    rc, out, err = _signal_at(args, "refine 10/100", signal.SIGINT)
    assert rc == 130, err
    assert "Ctrl-C: stopping after this refinement iteration and saving it" in _flat(err)
    text = _flat(out)
    stopped = int(text.split("stopped during the final refinement at iteration ")[1].split()[0])
    assert 10 <= stopped < 100
    assert f"at iteration {stopped} of 100 (saved; run the same command again to resume)" in text
    assert str(run / "refine.pt") in text  # listed among the files written
    # a kill at the resumed run's next tenth: refine.pt holds what it saved last
    start = f"resuming the final refinement at iteration {stopped} of 100"
    rc, _, err = _signal_at(args, " loss ", signal.SIGKILL, after=start)
    assert rc == -signal.SIGKILL, err
    saved = _refine_saved(err)[-1]
    assert saved > stopped
    done = slam(*args)
    assert done.returncode == 0, done.stderr
    resumed = int(done.stderr.split("resuming the final refinement at iteration ")[1].split()[0])
    assert resumed >= saved
    assert f"(resumed at iteration {resumed} of 100)" in _flat(done.stdout)
    assert "finished: 12 frames" in _flat(done.stdout) and not (run / "refine.pt").exists()
    # the same result as a run never interrupted (in this process: the same job)
    full = tmp_path / "full"
    cfg = build_config("tiny", overrides=[v for v in sets if v != "--set"])
    assert run_job(SlamJob(tiny_sequence, full, cfg, "slam")).finished
    assert (run / "poses.tum").read_text() == (full / "poses.tum").read_text()
    a, b = (torch.load(p / "field.pt", weights_only=True) for p in (run, full))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
