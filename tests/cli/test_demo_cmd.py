"""`slam demo` through the real executable: run, mesh and evaluate the bundled sample, then
print the headline table, which agrees with the metrics.json it wrote.

The cheapest honest setting: the `tiny` preset at 80x60 (realtime working resolution, every
frame) over the sample's 40 frames, a 0.2 m mesh, 5000 points and 2 depth-L1 views, no culling
nor view synthesis (culling the sample's GT mesh alone costs ~150 CPU s; both are tested
elsewhere). Measured: 24 CPU s (the test, with pytest's start), 38 s wall on 2 loaded cores."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.cli.slam_subprocess import slam

CHEAP = ("--preset", "tiny", "--views", "2", "--device", "cpu",
         "--set", "realtime.enabled=true", "--set", "realtime.offline=true",
         "--set", "mesh.voxel_size=0.2", "--set", "eval.samples=5000",
         "--set", "eval.cull=none", "--set", "eval.view_frames=0", "--set", "system.threads=1")


def _row(table: str, name: str) -> float:
    """The value of a `| name | value |` row of the printed table."""
    for line in table.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] == name:
            return float(cells[1])
    raise AssertionError(f"no row '{name}' in:\n{table}")


@pytest.mark.slow
def test_demo_runs_meshes_evaluates_and_prints_the_headline(tmp_path: Path) -> None:
    run = tmp_path / "demo"
    result = slam("demo", "-o", str(run), *CHEAP, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "Traceback" not in result.stderr
    for name in ("poses.tum", "field.pt", "mesh.ply", "metrics.json"):
        assert f"wrote {run / name}" in result.stdout, name
    timing = json.loads((run / "timing.json").read_text())
    assert timing["frames"] == 40 and timing["dropped_frames"] == 0  # the whole sample
    metrics = json.loads((run / "metrics.json").read_text())
    for key in ("ate_rmse_m", "accuracy_m", "completion_m", "completion_ratio", "depth_l1_m"):
        assert key in metrics, key
    assert _row(result.stdout, "ATE RMSE [cm]") == pytest.approx(100 * metrics["ate_rmse_m"],
                                                                 abs=1e-3)
    assert _row(result.stdout, "Acc. [cm]") == pytest.approx(100 * metrics["accuracy_m"],
                                                             abs=1e-3)
