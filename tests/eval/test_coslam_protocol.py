"""Co-SLAM's evaluation protocol: analytic answers for identical, moved and half-deleted
meshes, its culling rules, the saved views, and the report naming the protocol."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from slamcore.config import EvalConfig
from slamcore.eval.coslam_depth import look_at_up, sees_any, view_box
from slamcore.eval.depth import look_at, view_intrinsics
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.cull_coslam import coslam_cull
from slamcore.mesh.faces import keep_faces
from slamcore.workflows.evaluate.coslam import coslam_mesh_eval
from slamcore.workflows.evaluate.coslam_gt import FixedGroundTruth, cull_ground_truth
from slamcore.workflows.evaluate.mesh_protocol import MeshInputs, MeshOutcome
from slamcore.workflows.evaluate.own import OwnProtocol
from tests.eval.eval_meshes import grid_plane, moved, room

CFG = EvalConfig(protocol="coslam", samples=20_000, n_views=12, view_size=120,
                 view_focal=72.0, view_box="rgbd")
INTR = Intrinsics(width=64, height=48, fx=24.0, fy=24.0, cx=31.5, cy=23.5)


def _own(rec: TriangleMesh, gt: TriangleMesh, cfg: EvalConfig) -> MeshOutcome:
    """The own protocol on two meshes without cameras."""
    return OwnProtocol(cfg).evaluate(MeshInputs(rec, gt, ("rec", "gt"), None, "test"))


def centre_cameras() -> np.ndarray:
    """Six cameras at the room's centre looking along +-x, +-y, +-z and 12 diagonals, wide
    enough together to see every wall."""
    dirs = [d for d in np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1])).T.reshape(-1, 3)
            if np.any(d)]
    origin = np.array([0.0, 0.0, 1.25])
    dirs = np.asarray(dirs, float) + 1e-3 * np.arange(len(dirs))[:, None]  # no exact up vector
    return look_at(np.tile(origin, (len(dirs), 1)), origin + dirs)


def fixed(gt: TriangleMesh, folder: Path, cams: np.ndarray | None = None) -> FixedGroundTruth:
    """The fixed ground truth of `gt` culled with `cams` (default: the centre cameras) and
    no virtual camera, in memory."""
    cams = centre_cameras() if cams is None else cams
    return cull_ground_truth(gt, cams, INTR, folder, np.zeros((0, 4, 4)))


def nn_spacing(mesh: TriangleMesh, n: int) -> float:
    """Mean nearest-neighbour distance between two independent uniform samples of n points
    on a surface of area A (2-D Poisson process): 1 / (2 sqrt(n / A))."""
    a, b, c = (mesh.vertices[mesh.faces[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    return 0.5 / np.sqrt(n / area)


@pytest.mark.slow
def test_a_mesh_against_itself_scores_zero(tmp_path: Path) -> None:
    gt = room()
    cfg = dataclasses.replace(CFG, samples=200_000)  # Co-SLAM's count: spacing << 5 cm
    got = coslam_mesh_eval(gt, gt, cfg, fixed(gt, tmp_path), tmp_path, ("rec", "gt"), [])
    spacing = nn_spacing(gt, cfg.samples)
    r = got.reconstruction
    assert r.accuracy_m == pytest.approx(spacing, rel=0.15)  # sampling only: no real error
    assert r.completion_m == pytest.approx(spacing, rel=0.15)
    assert r.completion_ratio == 100.0
    assert got.depth is not None and got.depth.depth_l1_m == 0.0
    assert got.depth.n_views == CFG.n_views and got.depth.rec_missing_fraction == 0.0
    assert np.allclose(np.asarray(r.icp_transform), np.eye(4), atol=1e-9)
    assert got.cameras == len(centre_cameras())


@pytest.mark.slow
def test_a_moved_mesh_reads_one_cm_without_icp_and_zero_with_it(tmp_path: Path) -> None:
    gt = grid_plane(size=1.0, n=51)
    rec = moved(gt, (0.0, 0.0, 0.01))
    cfg = dataclasses.replace(CFG, n_views=0, samples=200_000)
    own = dataclasses.replace(cfg, protocol="own", cull="none", icp=False)
    no_icp = _own(rec, gt, own).reconstruction
    assert no_icp.accuracy_m == pytest.approx(0.01, rel=0.02)  # + ~1 mm sample spacing
    assert no_icp.completion_m == pytest.approx(0.01, rel=0.02)
    with_icp = coslam_mesh_eval(rec, gt, cfg, None, tmp_path, ("rec", "gt"), [])
    t = np.asarray(with_icp.reconstruction.icp_transform)
    assert t[2, 3] == pytest.approx(-0.01, abs=1e-6)
    spacing = nn_spacing(gt, cfg.samples)
    assert with_icp.reconstruction.accuracy_m == pytest.approx(spacing, rel=0.15)
    assert with_icp.reconstruction.accuracy_m < 0.002


def _without_share(mesh: TriangleMesh, share: float) -> TriangleMesh:
    """`mesh` without the faces whose centroid lies in the first `share` of its x extent."""
    centre = mesh.vertices[mesh.faces].mean(axis=1)[:, 0]
    lo, hi = mesh.vertices[:, 0].min(), mesh.vertices[:, 0].max()
    return keep_faces(mesh, centre >= lo + share * (hi - lo))


@pytest.mark.slow
def test_deleting_surface_raises_coslam_depth_l1_but_not_the_own_one(tmp_path: Path) -> None:
    gt = room(subdivisions=4)
    values, own_values = [], []
    for k, share in enumerate((0.0, 0.25, 0.5)):
        rec = _without_share(gt, share)
        (tmp_path / f"c{k}").mkdir()
        got = coslam_mesh_eval(rec, gt, CFG, fixed(gt, tmp_path / f"c{k}"), tmp_path / f"c{k}",
                               ("rec", "gt"), [])
        assert got.depth is not None
        values.append(got.depth.depth_l1_m)
        own = dataclasses.replace(CFG, protocol="own", cull="none", view_size=60,
                                  view_focal=36.0)
        own_depth = _own(rec, gt, own).depth
        assert own_depth is not None
        own_values.append(own_depth.depth_l1_m)
    assert values[0] == 0.0 and 0.0 < values[1] < values[2]
    assert max(own_values) < 1e-4  # pixels the reconstruction misses are skipped there


def test_culling_rules_of_coslam() -> None:
    # A back plane at z = 2 half hidden by a front plane at z = 1 covering x < 0.
    back = grid_plane(size=2.0, n=41, z=2.0)
    front = keep_faces(grid_plane(size=2.0, n=41, z=1.0),
                       grid_plane(size=2.0, n=41).vertices[grid_plane(size=2.0, n=41).faces]
                       .mean(axis=1)[:, 0] < -0.05)
    scene = TriangleMesh(vertices=np.concatenate([back.vertices, front.vertices]),
                         faces=np.concatenate([back.faces, front.faces + len(back.vertices)]))
    intr = Intrinsics(width=200, height=200, fx=40.0, fy=40.0, cx=99.5, cy=99.5)
    cam = np.eye(4)  # at the origin looking along +z
    culled = coslam_cull(scene, cam[None], intr)
    kept_back = culled.mesh.vertices[np.isclose(culled.mesh.vertices[:, 2], 2.0)]
    assert kept_back[:, 0].min() > -0.2  # the hidden half of the back plane is dropped
    assert np.isclose(culled.mesh.vertices[:, 2], 1.0).any()  # the front plane stays
    assert (culled.unseen_points[:, 0] < 0).all()
    # A virtual camera looking behind the front plane observes the hidden half, but a face
    # needs a trajectory camera's frustum too: with the real one looking away, nothing stays.
    away = look_at(np.zeros((1, 3)), np.array([[0.0, 0.0, -1.0]]))
    behind = look_at(np.array([[-0.5, 0.0, 1.5]]), np.array([[-0.5, 0.01, 2.0]]))
    assert coslam_cull(scene, away, intr, behind).mesh.is_empty


def test_views_are_saved_and_reused(tmp_path: Path) -> None:
    gt = room()
    rec = moved(gt, (0.0, 0.0, 0.02))
    first = coslam_mesh_eval(rec, gt, CFG, fixed(gt, tmp_path), tmp_path, ("r", "g"), [])
    assert first.views_file == tmp_path / f"sampled_poses_{CFG.n_views}.npz"
    assert first.views_file.is_file() and first.depth is not None
    second = coslam_mesh_eval(rec, gt, CFG, fixed(gt, tmp_path), tmp_path, ("r", "g"), [])
    assert second.depth is not None and second.depth.reused_views
    assert second.depth.depth_l1_m == first.depth.depth_l1_m
    other = dataclasses.replace(CFG, seed=1)
    third = coslam_mesh_eval(rec, gt, other, fixed(gt, tmp_path), tmp_path, ("r", "g"), [])
    assert third.depth is not None and not third.depth.reused_views


def test_view_box_and_look_at_follow_coslam() -> None:
    gt = room(extents=(4.0, 3.0, 2.5))
    replica, rgbd = view_box(gt, "replica"), view_box(gt, "rgbd")
    assert sorted(replica.extents) == pytest.approx(sorted([2.5 * 0.3, 3 * 0.7, 4 * 0.7]))
    assert sorted(rgbd.extents) == pytest.approx(sorted([2.5 * 0.3, 3 * 0.6, 4 * 0.6]))
    assert replica.transform[2, 3] - rgbd.transform[2, 3] == pytest.approx(0.4)
    pose = look_at_up(np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0]]))[0]
    assert np.allclose(pose[:3, 1], [0, 0, -1])  # image rows run down world z
    assert np.allclose(pose[:3, 0], [0, -1, 0])


def test_sees_any_matches_a_per_point_projection() -> None:
    rng = np.random.default_rng(0)
    pts = rng.uniform(-3, 3, (300, 3))
    poses = look_at_up(rng.uniform(-1, 1, (40, 3)), rng.normal(size=(40, 3)))
    intr = view_intrinsics(50, 30.0)
    expect = []
    for c2w in poses:
        cam = (pts - c2w[:3, 3]) @ c2w[:3, :3]
        z = cam[:, 2]
        u = intr.fx * cam[:, 0] / np.where(z > 0, z, 1) + intr.cx
        v = intr.fy * cam[:, 1] / np.where(z > 0, z, 1) + intr.cy
        expect.append(bool(((z >= 1e-5) & (u > 0) & (u < 50) & (v > 0) & (v < 50)).any()))
    assert sees_any(pts, poses, intr, block=64).tolist() == expect


def test_view_box_choice_and_giving_up_on_views_that_always_see_unseen_points(
        caplog: pytest.LogCaptureFixture) -> None:
    from slamcore.eval.coslam_depth import sample_views
    from slamcore.workflows.evaluate.coslam import box_kind

    auto = dataclasses.replace(CFG, view_box="auto")
    assert box_kind(auto, []) == "replica"  # Co-SLAM's --dataset_type default
    assert box_kind(auto, ["render", "/data/replica_office0/gt_mesh.ply"]) == "replica"
    assert box_kind(auto, ["tum", "/data/fr1/gt_mesh.ply"]) == "rgbd"
    assert box_kind(dataclasses.replace(CFG, view_box="replica"), ["tum"]) == "replica"
    # Unseen points all around the box: no view can avoid them, so sampling stops after
    # max_draws per wanted view instead of looping for ever.
    box = view_box(room(), "rgbd")
    rng = np.random.default_rng(0)
    shell = rng.normal(size=(4000, 3))
    shell = 10 * shell / np.linalg.norm(shell, axis=1, keepdims=True)
    views, drawn = sample_views(box, shell, 5, 0, view_intrinsics(50, 30.0), max_draws=100,
                                batch=100)
    assert len(views) == 0 and drawn == 500
    assert "only 0 of 5 views" in caplog.text
