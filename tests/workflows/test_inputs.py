"""The checks made before the heavy modules load (slamcore/workflows/run/inputs.py): they load
neither torch nor Open3D, and `slam run` / `slam map` refuse bad input with them alone.
Evaluating a mesh file never loads torch (its start-up is a third of `slam eval MESH`)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from slamcore.config import build_config
from slamcore.workflows.run.inputs import open_inputs

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_data"

#: Runs `slam ARGS` for each argument list in one interpreter: its exit code, and whether
#: torch or Open3D had been imported by then.
_PROBE = """
import json, sys
import cli.app
for args in json.loads(sys.argv[1]):
    sys.argv = ["slam", *args]
    try:
        cli.app.main()
        code = 0
    except SystemExit as exc:
        code = exc.code
    print(json.dumps([code, "torch" in sys.modules, "open3d" in sys.modules]), flush=True)
"""


@pytest.mark.slow
def test_the_module_loads_neither_torch_nor_open3d() -> None:
    code = "import sys, slamcore.workflows.run.inputs; print('torch' in sys.modules, 'open3d' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout.split()
    assert out == ["False", "False"]


@pytest.mark.slow
def test_bad_input_is_refused_before_torch_loads(tmp_path: Path) -> None:
    broken = tmp_path / "seq"
    shutil.copytree(SAMPLE, broken)
    (broken / "depth" / "000000.png").write_bytes(b"not a png")
    meta = tmp_path / "meta"
    shutil.copytree(SAMPLE, meta)
    data = json.loads((meta / "sequence.json").read_text())
    (meta / "sequence.json").write_text(json.dumps({**data, "format_version": 99}))
    cases = [["run", str(tmp_path / "nope"), "-o", str(tmp_path / "r1")],
             ["run", str(broken), "-o", str(tmp_path / "r2"), "--preset", "tiny"],
             ["map", str(meta), "-o", str(tmp_path / "r3"), "--preset", "tiny"],
             ["run", str(SAMPLE), "-o", str(tmp_path / "r4"), "--set", "nosuch.key=1"]]
    proc = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(cases)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300, check=False)
    results = [json.loads(line) for line in proc.stdout.splitlines()]
    assert results == [[1, False, False]] * len(cases), proc.stderr
    assert not any((tmp_path / f"r{i}").exists() for i in range(1, 5))


@pytest.mark.slow
def test_mesh_evaluation_never_loads_torch(tmp_path: Path) -> None:
    gt = str(SAMPLE / "gt_mesh.ply")
    cases = [["eval", gt, "--gt", gt, "--points", "2000", "--views", "5",
              "-o", str(tmp_path / "eval" / "metrics.json")]]
    proc = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(cases)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300, check=False)
    assert json.loads(proc.stdout.splitlines()[-1]) == [0, False, True], proc.stderr
    assert json.loads((tmp_path / "eval" / "metrics.json").read_text())["depth_l1_m"] < 1e-6


def test_open_inputs_reads_the_first_frame_at_the_working_resolution() -> None:
    cfg = build_config("realtime", overrides=["realtime.working_width=160",
                                              "realtime.working_height=120"])
    seq = open_inputs(SAMPLE, cfg)
    assert (seq.intrinsics.width, seq.intrinsics.height) == (160, 120)
    assert seq.frame(0).depth.shape == (120, 160)
