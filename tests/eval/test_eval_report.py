"""metrics.json, tables, timing log, plots and the comparison."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from slamcore.errors import EvaluationError, FormatError
from slamcore.eval.compare import compare
from slamcore.eval.plots import (
    error_colours,
    normalised_scores,
    plot_error_over_time,
    plot_trajectory,
    render_colored,
    top_down_axes,
    write_error_mesh,
)
from slamcore.eval.report import (
    Headline,
    Metrics,
    detail_table,
    markdown_table,
    metrics_dict,
    read_headline,
    write_metrics,
)
from slamcore.eval.timing import TimingResult, read_timing
from slamcore.eval.trajectory import ate
from slamcore.formats.ply import read_ply
from slamcore.formats.trajectory import Trajectory
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from tests.eval.eval_meshes import grid_plane

PNG = b"\x89PNG"


def _trajectories() -> tuple[Trajectory, Trajectory]:
    t = np.linspace(0, 4, 60)
    poses = np.tile(np.eye(4), (60, 1, 1))
    poses[:, :3, 3] = np.stack([np.cos(t) * 3, np.sin(t) * 2, 0.05 * t], axis=1)
    est = poses.copy()
    est[:, 0, 3] += 0.02 * np.sin(5 * t)
    return Trajectory(t, poses), Trajectory(t, est)


def test_timing_log_gives_fps_and_bad_logs_name_the_file(tmp_path: Path) -> None:
    path = tmp_path / "timing.json"
    path.write_text(json.dumps({"device": "NVIDIA H100", "frames": 300, "duration_s": 12.5,
                                "stages": {"track": 3.0}}))
    t = read_timing(path)
    assert t == TimingResult("NVIDIA H100", 300, 12.5) and t.fps == pytest.approx(24.0)
    assert TimingResult("cpu", 10, 0.0).fps is None
    with pytest.raises(FormatError, match="missing.json does not exist"):
        read_timing(tmp_path / "missing.json")
    path.write_text(json.dumps({"device": "cpu", "frames": 3}))
    with pytest.raises(FormatError, match="timing.json lacks the key 'duration_s'"):
        read_timing(path)
    path.write_text(json.dumps({"device": "cpu", "frames": -3, "duration_s": 1.0}))
    with pytest.raises(FormatError, match="'frames'"):
        read_timing(path)


def test_metrics_json_has_only_computable_keys_and_round_trips(tmp_path: Path) -> None:
    gt, est = _trajectories()
    m = Metrics(label="r1", ate=ate(gt, est), timing=TimingResult("cpu", 60, 30.0))
    data = metrics_dict(m)
    assert {"ate_rmse_m", "fps", "duration_s"} <= set(data)
    assert "accuracy_m" not in data and "depth_l1_m" not in data
    assert data["ate_rmse_m"] == pytest.approx(m.ate.rmse)  # type: ignore[union-attr]
    assert np.asarray(data["detail"]["ate"]["alignment"]).shape == (4, 4)
    path = write_metrics(tmp_path / "metrics.json", m)
    back = read_headline(path)
    assert back == m.headline() and back.fps == pytest.approx(2.0)
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(FormatError, match="bad.json"):
        read_headline(tmp_path / "bad.json")


def test_tables_show_centimetres_and_bold_the_best() -> None:
    rows = [Headline(ate_rmse_m=0.012, accuracy_m=0.03, completion_ratio=80.0),
            Headline(ate_rmse_m=0.02, accuracy_m=0.02, completion_ratio=90.0)]
    table = markdown_table(["a", "b"], rows)
    lines = table.splitlines()
    assert lines[0] == "| run | Acc. [cm] | Comp. ratio [%] | ATE RMSE [cm] |"
    assert lines[2] == "| a | 3.000 | 80.000 | **1.200** |"
    assert lines[3] == "| b | **2.000** | **90.000** | 2.000 |"
    gt, est = _trajectories()
    detail = detail_table(Metrics(ate=ate(gt, est)))
    assert "| ATE RMSE [cm] |" in detail and "matched poses | 60" in detail


def test_normalised_scores_are_relative_to_the_worst_run() -> None:
    rows = [Headline(accuracy_m=0.01, completion_ratio=90.0),
            Headline(accuracy_m=0.02, completion_ratio=45.0),
            Headline(accuracy_m=None, completion_ratio=60.0)]
    titles, scores = normalised_scores(rows)
    assert titles == ["Acc. [cm]", "Comp. ratio [%]"]
    np.testing.assert_allclose(scores[0], [0.5, 1.0, np.nan])
    np.testing.assert_allclose(scores[1], [0.5, 1.0, 0.75])


def test_trajectory_plots_are_pngs(tmp_path: Path) -> None:
    gt, est = _trajectories()
    result = ate(gt, est)
    assert top_down_axes(2) == (0, 1) and top_down_axes(1) == (2, 0)
    for path in (plot_trajectory(result, tmp_path / "top.png"),
                 plot_error_over_time(result, tmp_path / "err.png")):
        assert path.read_bytes()[:4] == PNG


@pytest.mark.slow
def test_error_colours_and_headless_render(tmp_path: Path) -> None:
    c = error_colours(np.array([0.0, 0.05, 1.0]), vmax=0.05)
    assert (c[1] == c[2]).all() and not (c[0] == c[1]).all()
    plane = grid_plane(1.0, n=3, z=2.0)
    red = TriangleMesh(vertices=plane.vertices, faces=plane.faces,
                       colors=np.tile(np.array([200, 0, 0], np.uint8), (9, 1)))
    intr = Intrinsics(width=40, height=40, fx=20.0, fy=20.0, cx=19.5, cy=19.5)
    image = render_colored(red, np.eye(4), intr)
    assert image.shape == (40, 40, 3)
    # centre: facing the camera, full shading; corner: beyond the plane, white background
    assert abs(int(image[20, 20, 0]) - 200) <= 2 and image[20, 20, 1] == 0
    assert (image[0, 0] == 255).all()
    ply, png = write_error_mesh(plane, np.linspace(0, 0.1, 9), 0.05, tmp_path / "e.ply",
                                tmp_path / "e.png")
    assert read_ply(ply).colors is not None and png.read_bytes()[:4] == PNG


def test_compare_writes_table_json_and_charts(tmp_path: Path) -> None:
    rows = [Headline(ate_rmse_m=0.01, duration_s=10.0), Headline(ate_rmse_m=0.03)]
    result = compare(["x", "y"], rows, tmp_path / "cmp")
    assert (tmp_path / "cmp" / "compare.md").read_text() == result.table
    data = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert data == [{"run": "x", "ate_rmse_m": 0.01, "duration_s": 10.0},
                    {"run": "y", "ate_rmse_m": 0.03}]
    assert all(p.exists() for p in result.written)
    with pytest.raises(EvaluationError, match="no runs"):
        compare([], [], tmp_path)


def test_the_two_protocols_depth_l1_never_share_one_label() -> None:
    # the own protocol's views are drawn anywhere in the ground truth's box (a partial
    # sequence reads large there), Co-SLAM's only where no unseen ground truth is in view
    from slamcore.eval.coslam_depth import CoslamDepthResult
    from slamcore.eval.depth import DepthResult
    from slamcore.eval.protocol import ProtocolRecord

    def table(protocol: str, depth: DepthResult | CoslamDepthResult) -> str:
        record = ProtocolRecord(protocol, "observed", "occlusion", 1, 1, 0, "none")
        return detail_table(Metrics(depth=depth, protocol=record))

    own = table("own", DepthResult(0.2, 0.2, 10, 12, 0.0, 500, 300.0, 0))
    coslam = table("coslam", CoslamDepthResult(0.004, 0.004, 10, 10, 12, 0.0, "replica"))
    assert "Depth L1, random views in the GT box [cm] | 20.000" in own
    assert "Depth L1, Co-SLAM's views of observed GT [cm] | 0.400" in coslam
    assert "| Depth L1 [cm] |" not in own + coslam
