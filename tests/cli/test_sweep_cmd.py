"""`slam sweep`: the table and paths printed, a rerun that skips, and user errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.app import app

FAST = ["--preset", "tiny", "--hidden", "16", "--seeds", "1", "--workers", "1",
        "--eval-points", "2000", "--eval-views", "4", "--set", "mesh.voxel_size=0.15",
        "--set", "eval.cull=none", "--set", "system.threads=1"]


def _invoke(*args: str):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(app, ["sweep", *args], catch_exceptions=False)


@pytest.mark.slow
def test_sweep_prints_the_table_and_the_paths(tiny_sequence: Path, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    result = _invoke(str(tiny_sequence), "-o", str(out), "--decoders", "relu", *FAST)
    assert result.exit_code == 0, result.output
    assert "relu-h16" in result.output and "ATE" in result.output
    for name in ("sweep.json", "report.md", "report.csv", "compare_bars.png",
                 "compare_normalised.png"):
        assert f"wrote {out / name}" in result.output.replace("\n", ""), name
    assert "1 runs done, 0 already finished" in result.output
    runs = json.loads((out / "sweep.json").read_text())["runs"]
    assert [(r["name"], r["status"]) for r in runs] == [("relu-h16-s0", "done")]
    again = _invoke(str(tiny_sequence), "-o", str(out), "--decoders", "relu", *FAST)
    assert again.exit_code == 0 and "0 runs done, 1 already finished" in again.output


@pytest.mark.parametrize("args, message", [
    (["--decoders", "relu,nope"], "unknown decoder 'nope' (valid: relu, swish-selu-mish"),
    (["--decoders", ","], "--decoders is empty"),
    (["--decoders", "relu", "--hidden", "0"], "--hidden must be positive, got 0"),
    (["--decoders", "relu", "--layers", "two"], "--layers: 'two' is not an integer"),
])
def test_bad_options_are_one_red_line(tiny_sequence: Path, tmp_path: Path, args: list[str],
                                      message: str) -> None:
    result = _invoke(str(tiny_sequence), "-o", str(tmp_path / "s"), *args)
    assert result.exit_code == 1
    assert message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "s").exists()


def test_decoders_is_required(tiny_sequence: Path) -> None:
    assert _invoke(str(tiny_sequence)).exit_code == 2
