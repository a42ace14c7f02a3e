"""`slam run --camera` and `slam prepare RECORDING.db3` through the installed entry point."""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

import pytest

from tests.cli.slam_subprocess import read_until, slam, start, user_env


@pytest.mark.slow
def test_without_pyrealsense2_the_camera_is_one_line_with_the_pip_command(
        tmp_path: Path) -> None:
    hidden = tmp_path / "hide"
    hidden.mkdir()
    (hidden / "pyrealsense2.py").write_text("raise ImportError('hidden by the test')\n")
    env = {**user_env(400), "PYTHONPATH": os.pathsep.join(
        [str(hidden), *filter(None, [os.environ.get("PYTHONPATH")])])}
    proc = slam("run", "--camera", "realsense", "-o", tmp_path / "run", env=env)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    lines = [ln for ln in (proc.stdout + proc.stderr).splitlines() if ln.strip()]
    assert lines == ["error: RealSense support needs pyrealsense2, which is not installed: "
                     "pip install 'slam[camera]' (or pip install 'pyrealsense2>=2.55')"]
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_prepare_and_run_a_recording_from_the_command_line(sample_recording: Path,
                                                           tmp_path: Path) -> None:
    prep = slam("prepare", sample_recording, "-o", tmp_path / "seq")
    assert prep.returncode == 0, prep.stderr
    assert "realsense, 40 frames, 320x240" in prep.stdout
    run = slam("run", "--camera", f"realsense:{sample_recording}", "--offline", "-o",
               tmp_path / "run", "--set", "system.threads=1",
               "--set", "mapping.final_iterations=0")
    text = " ".join(run.stdout.split())
    assert run.returncode == 0, run.stdout + run.stderr
    assert f"capture ended by the end of {sample_recording}:" in text
    record = tmp_path / "run" / "sequence"  # recorded by default, a recording's run too
    assert "dropped 0" in text and f"as the prepared sequence {record}" in text
    assert "finished: 40 frames" in text
    mesh = slam("mesh", tmp_path / "run", "--voxel", "0.05")  # reads the recorded frames
    assert mesh.returncode == 0, mesh.stdout + mesh.stderr
    assert (tmp_path / "run" / "mesh.ply").is_file()


@pytest.mark.slow
@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT")
def test_ctrl_c_ends_the_capture_and_the_run_finishes(sample_recording: Path,
                                                      tmp_path: Path) -> None:
    run = tmp_path / "run"
    proc = start("run", "--camera", f"realsense:{sample_recording}", "--offline", "-o", run,
                 "--set", "system.threads=1", "--set", "mapping.final_iterations=20")
    try:
        read_until(proc, "first frame 60/60", timeout=240)
        proc.send_signal(signal.SIGINT)  # a real Ctrl-C, through the CLI's handler
        out, err = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = " ".join(out.split())
    assert proc.returncode == 0, out + err  # a finished run, not an interrupted one
    assert "capture ended by Ctrl-C" in text
    frames = int(text.split("finished: ")[1].split()[0])
    assert 1 <= frames < 40
    poses = [ln for ln in (run / "poses.tum").read_text().splitlines() if ln.strip()]
    assert len(poses) == frames and (run / "sequence" / "sequence.json").is_file()
    assert json.loads((run / "timing.json").read_text())["refine_iterations"] == 20
