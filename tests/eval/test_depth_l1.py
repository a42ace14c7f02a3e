"""Depth L1 over virtual views rendered by ray casting."""

from __future__ import annotations

import numpy as np
import pytest

from slamcore.errors import EvaluationError
from slamcore.eval.depth import depth_l1, look_at, view_intrinsics, virtual_views
from slamcore.mesh.raycast import project
from tests.eval.eval_meshes import box, grid_plane, moved

ROOM = box(lo=(-2.0, -1.5, 0.0), hi=(2.0, 1.5, 2.5))


def test_look_at_points_the_optical_axis_at_the_target() -> None:
    rng = np.random.default_rng(0)
    origins, targets = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    targets[0] = origins[0] + [0.0, 0.0, -2.0]  # straight down: the degenerate up vector
    poses = look_at(origins, targets)
    rot = poses[:, :3, :3]
    np.testing.assert_allclose(rot @ rot.transpose(0, 2, 1), np.tile(np.eye(3), (50, 1, 1)),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0)
    intr = view_intrinsics(101, 80.0)
    for pose, target in zip(poses, targets):
        u, v, z = project(target[None], pose, intr)
        assert u[0] == pytest.approx(50.0) and v[0] == pytest.approx(50.0) and z[0] > 0


def test_virtual_views_lie_inside_the_bounds() -> None:
    poses = virtual_views(ROOM, 200, np.random.default_rng(1))
    lo, hi = ROOM.bounds()
    assert np.all((poses[:, :3, 3] >= lo) & (poses[:, :3, 3] <= hi))


def test_a_mesh_against_itself_gives_zero() -> None:
    r = depth_l1(ROOM, ROOM, n_views=12, size=48, focal=30.0, seed=2)
    assert r.depth_l1_m == 0.0
    assert r.n_views == 12 and r.rec_missing_fraction == 0.0


def test_a_floor_raised_one_cm_seen_from_straight_above_gives_one_cm() -> None:
    gt = grid_plane(20.0, n=5)
    rec = moved(gt, (0.0, 0.0, 0.01))
    origins = np.array([[0.0, 0.0, 1.0], [0.5, -0.3, 2.0]])
    views = look_at(origins, origins - [0.0, 0.0, 1.0])
    r = depth_l1(rec, gt, n_views=2, size=32, focal=20.0, views=views)
    assert r.depth_l1_m == pytest.approx(0.01, abs=1e-5)
    assert r.n_views == 2


def test_views_with_too_little_ground_truth_are_skipped() -> None:
    gt = grid_plane(20.0, n=5)
    origins = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    views = look_at(origins, origins + [[0.0, 0.0, -1.0], [1.0, 0.0, 1.0]])  # down, up
    r = depth_l1(gt, gt, n_views=2, size=32, focal=20.0, views=views, min_valid_fraction=0.2)
    assert r.n_views == 1 and r.n_drawn == 2
    with pytest.raises(EvaluationError, match="none of 2 virtual views"):
        depth_l1(gt, gt, n_views=2, size=32, focal=20.0, views=views, min_valid_fraction=1.01)


def test_random_views_are_reproducible_and_see_a_shift() -> None:
    shifted = moved(ROOM, (0.02, 0.0, 0.0))
    a = depth_l1(shifted, ROOM, n_views=10, size=32, focal=20.0, seed=4)
    b = depth_l1(shifted, ROOM, n_views=10, size=32, focal=20.0, seed=4)
    assert a == b
    assert 0.0 < a.depth_l1_m < 0.1


def test_block_centre_rays_are_the_mean_of_their_pixels_rays() -> None:
    from slamcore.geometry.intrinsics import camera_directions

    intr = view_intrinsics(12, 9.0)
    full = camera_directions(intr).reshape(12, 12, 3).astype(np.float64)
    blocks = full.reshape(3, 4, 3, 4, 3).mean(axis=(1, 3))  # 4 x 4 pixel blocks
    np.testing.assert_allclose(camera_directions(intr, 4).reshape(3, 3, 3), blocks, atol=1e-6)
    np.testing.assert_array_equal(camera_directions(intr, 1), camera_directions(intr))


def test_a_pixel_stride_estimates_the_every_pixel_depth_l1() -> None:
    """The own protocol's default stride (eval.depth_stride 4) against every pixel, on a room
    whose reconstruction is 3 % too large (errors from 0 at the centre to 8 cm): docs/evaluation.md
    "own, the default" states agreement within 0.5 % of the figure (stride 8 would miss it here)."""
    from tests.eval.eval_meshes import room, scaled

    gt = room(subdivisions=2)
    centre = np.array([0.0, 0.0, 1.25])
    rec = moved(scaled(moved(gt, tuple(-centre)), 1.03), tuple(centre))
    full = depth_l1(rec, gt, n_views=40, size=120, focal=72.0, seed=3)
    fast = depth_l1(rec, gt, n_views=40, size=120, focal=72.0, seed=3, stride=4)
    assert full.stride == 1 and fast.stride == 4 and fast.n_views == full.n_views == 40
    assert 0.01 < full.depth_l1_m < 0.08
    assert fast.depth_l1_m == pytest.approx(full.depth_l1_m, rel=0.005)
