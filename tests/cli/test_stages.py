"""The SLAM stages on the command line: help, exit codes, printed paths."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.app import app

runner = CliRunner()


def test_help_lists_every_stage() -> None:
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for name in ("prepare", "track", "map", "run", "mesh", "eval", "demo"):
        assert name in result.output


def test_run_on_a_folder_that_is_not_prepared_is_one_red_line(tmp_path: Path) -> None:
    result = runner.invoke(app, ["run", str(tmp_path), "-o", str(tmp_path / "run")])
    assert result.exit_code == 1
    assert "is not a prepared sequence" in result.output
    assert "Traceback" not in result.output


def test_usage_errors_exit_2(tiny_sequence: Path, tmp_path: Path) -> None:
    assert runner.invoke(app, ["run", str(tiny_sequence), "--offline"]).exit_code == 2
    result = runner.invoke(app, ["run", str(tiny_sequence), "--decoder", "nope",
                                 "-o", str(tmp_path / "r")])
    assert result.exit_code == 1 and "valid:" in result.output


@pytest.mark.slow
def test_run_then_mesh_print_what_they_wrote(tiny_sequence: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    result = runner.invoke(app, ["run", str(tiny_sequence), "-o", str(run), "--preset", "tiny",
                                 "--decoder", "swish-selu-mish", "--set", "mapping.iterations=2"])
    assert result.exit_code == 0, result.output
    assert f"wrote {run / 'poses.tum'}" in result.output.replace("\n", "")
    assert "finished: 12 frames" in result.output
    mesh = runner.invoke(app, ["mesh", str(run), "--voxel", "0.25"])
    assert mesh.exit_code == 0, mesh.output
    assert (run / "mesh.ply").is_file()
    bad = runner.invoke(app, ["run", str(tiny_sequence), "-o", str(run), "--preset", "tiny",
                              "--hidden", "64"])
    assert bad.exit_code == 1 and "different 'field'" in bad.output
