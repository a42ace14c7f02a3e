"""Co-SLAM's fixed culled ground truth: one per sequence, whatever frames a run used; virtual
cameras by the stated rule; the sampling floor beside accuracy; the pixel-centre look-up;
stale files recomputed; a sequence without ground truth refused in one line."""

from __future__ import annotations

import dataclasses
import json
import logging
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from slamcore.config import EvalConfig
from slamcore.errors import EvaluationError
from slamcore.eval.depth import look_at
from slamcore.formats.ply import write_ply
from slamcore.formats.trajectory import Trajectory, read_tum, write_tum
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.cull_coslam import coslam_cull, coslam_masks, coslam_visibility
from slamcore.mesh.raycast import raycasting_scene
from slamcore.mesh.virtual_cameras import place_virtual_cameras
from slamcore.workflows.evaluate.evaluate import evaluate_files
from slamcore.workflows.evaluate.inputs import read_sequence_info, run_cameras
from slamcore.workflows.prepare.prepare import PrepareOptions, prepare
from tests.eval.eval_meshes import grid_plane, moved, room

CFG = EvalConfig(protocol="coslam", samples=20_000, n_views=4, view_size=60, view_focal=36.0,
                 view_box="rgbd")
INTR = Intrinsics(width=64, height=48, fx=24.0, fy=24.0, cx=31.5, cy=23.5)


def _join(*meshes: TriangleMesh) -> TriangleMesh:
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return TriangleMesh(np.concatenate([m.vertices for m in meshes]),
                        np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]))


def room_with_table() -> TriangleMesh:
    """A 4 x 3 x 2.5 m room with a 1 x 1 m table top 0.7 m above the floor at its centre."""
    return _join(room(subdivisions=4), grid_plane(size=1.0, n=11, z=0.7))


def overhead_cameras(n: int = 12) -> np.ndarray:
    """Cameras 2 m up, looking down and outwards: none sees under the table."""
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    origins = np.stack([0.6 * np.cos(angles), 0.6 * np.sin(angles), np.full(n, 2.0)], 1)
    targets = np.stack([1.5 * np.cos(angles), 1.5 * np.sin(angles), np.zeros(n)], 1)
    return look_at(origins, targets + [[1e-3, 0, 0]])


@pytest.fixture(scope="module")
def rendered(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The room rendered along 12 overhead poses at 64x48 (kind `render`)."""
    folder = tmp_path_factory.mktemp("fixed")
    mesh = write_ply(folder / "room.ply", room_with_table())
    traj = folder / "traj.txt"
    np.savetxt(traj, overhead_cameras().reshape(-1, 16))
    seq = folder / "seq"
    prepare(mesh, seq, options=PrepareOptions(trajectory=traj, size="64x48", fx=24.0,
                                              fy=24.0, cx=31.5, cy=23.5))
    return seq


def _evaluate(seq: Path, frames: slice, out: Path, cfg: EvalConfig = CFG
              ) -> dict[str, object]:
    """Score the ground truth moved 1 cm, as a run that processed `frames` would be."""
    out.mkdir(parents=True, exist_ok=True)
    info = read_sequence_info(seq)
    assert info.gt_traj is not None and info.gt_mesh is not None
    gt = read_tum(info.gt_traj)
    est = write_tum(out / "poses.tum", Trajectory(gt.timestamps[frames], gt.poses[frames]))
    from slamcore.formats.ply import read_ply

    rec = write_ply(out / "mesh.ply", moved(read_ply(info.gt_mesh), (0.0, 0.0, 0.01)))
    report = evaluate_files(rec, info.gt_mesh, est, info.gt_traj, cfg, out,
                            cameras=run_cameras(info, est, cfg), hints=(info.source,))
    return json.loads(report.metrics_path.read_text())


def _numbers(text: str) -> tuple[int, float, int]:
    found = re.search(r"(\d+) faces, ([\d.]+) m², (\d+) unseen points", text)
    assert found, text
    return int(found[1]), float(found[2]), int(found[3])


@pytest.mark.slow
def test_two_runs_with_other_frames_score_against_the_same_ground_truth(
        rendered: Path, tmp_path: Path) -> None:
    every = _evaluate(rendered, slice(None), tmp_path / "every")
    few = _evaluate(rendered, slice(0, 12, 5), tmp_path / "few")  # 3 of the 12 frames
    a, b = every["protocol"], few["protocol"]
    assert isinstance(a, dict) and isinstance(b, dict)
    assert _numbers(a["fixed_gt"]) == _numbers(b["fixed_gt"])
    assert "made now" in a["fixed_gt"] and "reused" in b["fixed_gt"]
    assert a["cull_cameras"] == b["cull_cameras"] == 6  # every 2nd of the 12 poses
    assert "every 2nd pose of the whole ground-truth trajectory's 12" in a["culling_text"]
    for key in ("accuracy_m", "completion_m", "completion_ratio", "accuracy_floor_m"):
        assert every[key] == few[key]
    record = json.loads((rendered / "coslam" / "culling.json").read_text())
    assert record["unseen_points"] == _numbers(a["fixed_gt"])[2]
    assert record["virtual_cameras"] == a["virtual_cameras"] > 0


@pytest.mark.slow
def test_a_frame_subset_is_scored_against_its_source_s_ground_truth(rendered: Path,
                                                                     tmp_path: Path) -> None:
    from slamcore.data.subset import subset_sequence

    sub = subset_sequence(rendered, tmp_path / "sub", "0:12:4").path  # 3 of the 12 frames
    whole = _evaluate(rendered, slice(None), tmp_path / "whole")
    part = _evaluate(sub, slice(None), tmp_path / "part")
    a, b = whole["protocol"], part["protocol"]
    assert isinstance(a, dict) and isinstance(b, dict)
    assert _numbers(a["fixed_gt"]) == _numbers(b["fixed_gt"]) and b["trajectory_cameras"] == 12
    assert whole["accuracy_m"] == part["accuracy_m"]


@pytest.mark.slow
def test_the_ground_truth_against_itself_reads_the_reported_floor(rendered: Path,
                                                                  tmp_path: Path) -> None:
    cfg = dataclasses.replace(CFG, n_views=0)
    moved_report = _evaluate(rendered, slice(None), tmp_path / "moved", cfg)
    info = read_sequence_info(rendered)
    assert info.gt_mesh is not None and info.gt_traj is not None
    report = evaluate_files(info.gt_mesh, info.gt_mesh, None, None, cfg, tmp_path / "self",
                            cameras=run_cameras(info, None, cfg), hints=(info.source,))
    itself = json.loads(report.metrics_path.read_text())
    floor = moved_report["accuracy_floor_m"]
    assert isinstance(floor, float) and floor > 0
    assert itself["accuracy_m"] == pytest.approx(floor, rel=0.10)
    denser = _evaluate(rendered, slice(None), tmp_path / "dense",
                       dataclasses.replace(cfg, samples=80_000))
    assert denser["accuracy_floor_m"] == pytest.approx(floor / 2, rel=0.15)  # ~ 1 / sqrt(N)


@pytest.mark.slow
def test_files_made_with_other_settings_are_recomputed(rendered: Path, tmp_path: Path,
                                                       caplog: pytest.LogCaptureFixture) -> None:
    seq = tmp_path / "seq"
    shutil.copytree(rendered, seq)
    cfg = dataclasses.replace(CFG, n_views=0)
    _evaluate(seq, slice(None), tmp_path / "a", cfg)
    caplog.set_level(logging.INFO)
    _evaluate(seq, slice(None), tmp_path / "b", dataclasses.replace(cfg, cull_stride=3))
    assert "recomputing the fixed culled ground truth" in caplog.text
    assert json.loads((seq / "coslam" / "culling.json").read_text())["cameras"] == 4
    caplog.clear()
    record = json.loads((seq / "coslam" / "culling.json").read_text())
    record["key"]["gt_mesh"] = "another mesh"
    (seq / "coslam" / "culling.json").write_text(json.dumps(record))
    third = _evaluate(seq, slice(None), tmp_path / "c", dataclasses.replace(cfg, cull_stride=3))
    assert "recomputing" in caplog.text
    assert isinstance(third["protocol"], dict) and "made now" in third["protocol"]["fixed_gt"]


def test_a_sequence_without_its_trajectory_is_refused_in_one_line(rendered: Path,
                                                                  tmp_path: Path) -> None:
    seq = tmp_path / "seq"
    shutil.copytree(rendered, seq)
    (seq / "groundtruth.tum").unlink()
    info = read_sequence_info(seq)
    assert info.gt_mesh is not None
    est = write_tum(tmp_path / "est.tum", read_tum(rendered / "groundtruth.tum"))
    with pytest.raises(EvaluationError) as err:
        evaluate_files(info.gt_mesh, info.gt_mesh, None, None, CFG, tmp_path / "out",
                       cameras=run_cameras(info, est, CFG))
    assert "needs the sequence's ground-truth mesh and trajectory" in str(err.value)
    assert "\n" not in str(err.value)


def test_virtual_cameras_observe_what_the_trajectory_leaves_occluded() -> None:
    scene = room_with_table()
    cams = overhead_cameras()
    virtual = place_virtual_cameras(scene, cams, INTR)
    assert len(virtual) >= 1
    np.testing.assert_array_equal(virtual, place_virtual_cameras(scene, cams, INTR))
    lo, hi = scene.bounds()
    assert np.all((virtual[:, :3, 3] > lo) & (virtual[:, :3, 3] < hi))
    under = np.flatnonzero((np.abs(scene.vertices[:, :2]) < 0.4).all(1)
                           & (scene.vertices[:, 2] == 0.0))  # the floor under the table
    assert len(under) >= 9
    in_frustum, seen = coslam_visibility(scene, cams, INTR)
    assert in_frustum[under].all() and not seen[under].any()  # in view, but hidden
    seen_too = coslam_visibility(scene, cams, INTR, virtual)[1]
    assert seen_too[under].mean() > 0.9
    assert len(coslam_cull(scene, cams, INTR, virtual).mesh.faces) > len(
        coslam_cull(scene, cams, INTR).mesh.faces)


def test_the_occlusion_look_up_reads_the_pixel_centre_not_its_corner() -> None:
    # Camera at the origin looking along +z; a back plane at z = 2 and a thin strip at z = 1
    # covering image columns 0.8 .. 1.3. A back-plane point projecting to column 1.2 lies in
    # pixel 1: the ray through the pixel's centre (1.5) misses the strip, the ray through its
    # corner (1.0) hits it. Co-SLAM (pyrender samples pixel [v, u] at its centre) observes it.
    intr = Intrinsics(width=4, height=4, fx=10.0, fy=10.0, cx=0.0, cy=0.0)
    back = grid_plane(size=4.0, n=5, z=2.0)
    strip = TriangleMesh(np.array([[0.08, -5, 1], [0.13, -5, 1], [0.13, 5, 1], [0.08, 5, 1]],
                                  float), np.array([[0, 1, 2], [0, 2, 3]]))
    mesh = _join(back, strip)
    point = np.array([[0.12 * 2.0, 0.22 * 2.0, 2.0]])  # projects to (1.2, 2.2)
    inside, observed = coslam_masks(raycasting_scene(mesh), point, np.eye(4), intr, 0.03, 10.0)
    assert inside[0] and observed[0]
    # The other way round: a strip over columns 1.4 .. 1.6 covers the centre, not the corner.
    centre_strip = TriangleMesh(strip.vertices + [0.06, 0.0, 0.0], strip.faces)
    scene = raycasting_scene(_join(back, centre_strip))
    assert not coslam_masks(scene, point, np.eye(4), intr, 0.03, 10.0)[1][0]
