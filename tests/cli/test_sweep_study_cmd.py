"""The thesis' study on the command line: `slam sweep --variants`, the colour flags, the
report of a partial sweep, and a preset's own decoder width kept by `slam run` unless a
flag changes it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.app import app

FAST = ["--preset", "tiny", "--seeds", "1", "--workers", "1", "--eval-points", "2000",
        "--eval-views", "4", "--set", "mesh.voxel_size=0.15", "--set", "eval.cull=none",
        "--set", "system.threads=1"]
QUICK = ["--set", "mapping.first_iterations=2", "--set", "mapping.iterations=1",
         "--set", "tracking.iterations=1"]


def _invoke(*args: str):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(app, list(args), catch_exceptions=False)


def _decoder(run: Path) -> tuple[int, int, int, int]:
    d = json.loads((run / "manifest.json").read_text())["config"]["field"]["decoder"]
    return d["sdf_hidden"], d["color_hidden"], d["sdf_layers"], d["color_layers"]


@pytest.mark.slow
def test_run_keeps_the_alt_presets_width_unless_a_flag_changes_it(tiny_sequence: Path,
                                                                   tmp_path: Path) -> None:
    own = _invoke("run", str(tiny_sequence), "-o", str(tmp_path / "own"), "--preset", "tiny",
                  "--decoder", "swish-selu-mish-alt", *QUICK)
    assert own.exit_code == 0, own.output
    assert _decoder(tmp_path / "own") == (128, 128, 5, 3)  # tiny's own width is 16
    flag = _invoke("run", str(tiny_sequence), "-o", str(tmp_path / "flag"), "--preset", "tiny",
                   "--decoder", "swish-selu-mish-alt", "--hidden", "64", "--color-layers", "2",
                   *QUICK)
    assert flag.exit_code == 0, flag.output
    assert _decoder(tmp_path / "flag") == (64, 64, 5, 2)


@pytest.mark.slow
def test_sweep_variants_and_report_only(tiny_sequence: Path, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    result = _invoke("sweep", str(tiny_sequence), "-o", str(out), "--variants",
                     "swish-selu-mish-alt:ch16:cl2", *FAST)
    assert result.exit_code == 0, result.output
    runs = json.loads((out / "sweep.json").read_text())["runs"]
    assert [(r["name"], r["status"]) for r in runs] == [
        ("swish-selu-mish-alt-h128-ch16-cl2-s0", "done")]
    assert _decoder(out / runs[0]["folder"]) == (128, 16, 5, 2)
    partial = _invoke("sweep", str(tiny_sequence), "-o", str(out), "--variants",
                      "swish-selu-mish-alt:ch16:cl2,relu:s2", "--report-only", *FAST)
    assert partial.exit_code == 0, partial.output
    assert not (out / "relu-h32-s0").exists()  # nothing ran
    text = (out / "report.md").read_text()
    assert "| relu-h32 | relu | 32 | 2 | 0/2 |" in text and "s0 not run, s1 not run" in text
    assert "- relu-h32-s1: not run" in text


@pytest.mark.slow
def test_sweep_grid_takes_the_colour_flags(tiny_sequence: Path, tmp_path: Path) -> None:
    out = tmp_path / "grid"
    result = _invoke("sweep", str(tiny_sequence), "-o", str(out), "--decoders", "relu",
                     "--hidden", "16", "--color-hidden", "8", "--color-layers", "3",
                     *FAST)
    assert result.exit_code == 0, result.output
    assert _decoder(out / "relu-h16-ch8-cl3-s0") == (16, 8, 2, 3)


@pytest.mark.parametrize("args, message", [
    (["--variants", "relu,nope"], "unknown decoder 'nope' (valid: relu, swish-selu-mish"),
    (["--variants", "relu:q2"], "'q2' in 'relu:q2' is not one of hN (hidden)"),
    (["--variants", "relu", "--hidden", "32"], "--variants replaces --decoders"),
])
def test_bad_variants_are_one_red_line(tiny_sequence: Path, tmp_path: Path, args: list[str],
                                       message: str) -> None:
    result = _invoke("sweep", str(tiny_sequence), "-o", str(tmp_path / "s"), *args)
    assert result.exit_code == 1
    assert message in result.output.replace("\n", "") and "Traceback" not in result.output
    assert not (tmp_path / "s").exists()


def test_sweep_needs_decoders_or_variants(tiny_sequence: Path, tmp_path: Path) -> None:
    assert _invoke("sweep", str(tiny_sequence)).exit_code == 2
    both = _invoke("sweep", str(tiny_sequence), "--decoders", "relu", "--variants", "relu")
    assert both.exit_code == 2 and "either --decoders" in both.output
