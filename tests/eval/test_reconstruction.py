"""Accuracy / completion / ratio: analytic cases, a brute-force oracle, ICP and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from slamcore.errors import EvaluationError
from slamcore.eval.inputs import check_mesh, check_same_units
from slamcore.eval.reconstruction import (
    distance_to_mesh,
    face_areas,
    nearest_distances,
    point_distances,
    reconstruction_metrics,
    sample_surface,
    summarise,
)
from slamcore.geometry.meshdata import TriangleMesh
from tests.eval.eval_meshes import box, grid_plane, moved, room, scaled

N = 20_000


def expected_nn_distance(height: float, density: float) -> float:
    """E[sqrt(h^2 + R^2)] for the nearest point of a planar Poisson process of `density` seen
    from height h: R^2 is exponential with rate pi * density."""
    x = np.linspace(0, 40, 400_001) / (np.pi * density)
    pdf = np.pi * density * np.exp(-np.pi * density * x)
    return float(np.trapezoid(np.sqrt(height**2 + x) * pdf, x))


def test_samples_are_on_the_surface_and_area_weighted() -> None:
    rng = np.random.default_rng(0)
    mesh = box(hi=(2.0, 1.0, 0.5))
    pts = sample_surface(mesh, N, rng)
    assert distance_to_mesh(pts, mesh).max() < 1e-6
    # share of points on the two 2 x 1 faces = their share of the area (4 / 7)
    on_big = np.isclose(pts[:, 2], 0.0) | np.isclose(pts[:, 2], 0.5)
    assert on_big.mean() == pytest.approx(4 / 7, abs=0.015)
    assert face_areas(mesh).sum() == pytest.approx(7.0)
    again = sample_surface(mesh, N, np.random.default_rng(0))
    np.testing.assert_array_equal(pts, again)


def test_the_sampler_draws_the_faces_rng_choice_draws() -> None:
    from slamcore.eval.reconstruction import SurfaceSampler

    mesh = room(subdivisions=3)
    areas = face_areas(mesh)
    sampler = SurfaceSampler(mesh)
    for seed in range(3):
        rng_a, rng_b = np.random.default_rng(seed), np.random.default_rng(seed)
        want = rng_a.choice(len(areas), size=5000, p=areas / areas.sum())
        got = sampler.faces(5000, rng_b)
        np.testing.assert_array_equal(got, want)
        assert rng_a.random() == rng_b.random()  # the generators are left in the same state


def test_identical_meshes_give_errors_at_the_sampling_scale() -> None:
    mesh = grid_plane(1.0)
    r = reconstruction_metrics(mesh, mesh, n_points=N)
    spacing = np.sqrt(1.0 / N)  # mean NN distance of a Poisson sample is 0.5 * spacing
    assert 0.4 * spacing < r.accuracy_m < 0.6 * spacing
    assert 0.4 * spacing < r.completion_m < 0.6 * spacing
    assert r.completion_ratio == 100.0 and r.fscore == 100.0


def test_plane_moved_one_cm_along_its_normal_gives_one_cm() -> None:
    gt = grid_plane(1.0)
    r = reconstruction_metrics(moved(gt, (0, 0, 0.01)), gt, n_points=N, seed=3)
    expected = expected_nn_distance(0.01, N / 1.0)
    # the sampling bias is small and known: E[sqrt(h^2 + R^2)] - h
    assert expected - 0.01 < 0.0015
    assert r.accuracy_m == pytest.approx(expected, abs=3e-4)
    assert r.completion_m == pytest.approx(expected, abs=3e-4)
    assert r.completion_ratio == 100.0
    r_tight = reconstruction_metrics(moved(gt, (0, 0, 0.01)), gt, n_points=N,
                                     completion_threshold=0.005, fscore_threshold=0.005)
    assert r_tight.completion_ratio == 0.0 and r_tight.fscore == 0.0


def test_fast_path_agrees_with_brute_force_nearest_neighbours() -> None:
    rng = np.random.default_rng(5)
    rec = box(hi=(1.0, 0.8, 0.6))
    gt = moved(box(hi=(1.1, 0.7, 0.6)), (0.02, -0.01, 0.03))
    rec_pts, gt_pts = sample_surface(rec, 1500, rng), sample_surface(gt, 1200, rng)
    pair = np.linalg.norm(rec_pts[:, None, :] - gt_pts[None, :, :], axis=-1)
    brute_acc, brute_comp = pair.min(axis=1), pair.min(axis=0)
    np.testing.assert_allclose(nearest_distances(rec_pts, gt_pts), brute_acc, rtol=1e-12)
    r = summarise(point_distances(rec_pts, gt_pts), 0.05, 0.03, 1500, 5)
    assert r.accuracy_m == pytest.approx(brute_acc.mean(), rel=1e-12)
    assert r.completion_m == pytest.approx(brute_comp.mean(), rel=1e-12)
    assert r.completion_ratio == pytest.approx(100 * np.mean(brute_comp < 0.05))
    p, q = 100 * np.mean(brute_acc < 0.03), 100 * np.mean(brute_comp < 0.03)
    assert r.fscore == pytest.approx(2 * p * q / (p + q))


def test_nearest_distances_agree_with_scipy_for_far_query_points() -> None:
    """Unseen ground truth lies metres from a partial reconstruction: the case that made
    scipy's tree slow, and the one where a float32 search would round."""
    rng = np.random.default_rng(8)
    points = rng.random((20_000, 3))
    query = np.concatenate([rng.random((5_000, 3)), 3.0 + 5.0 * rng.random((5_000, 3))])
    ref, _ = cKDTree(points).query(query, k=1)
    np.testing.assert_allclose(nearest_distances(query, points), ref, rtol=1e-12, atol=0)


def test_icp_removes_a_small_misalignment() -> None:
    gt = box(hi=(1.0, 0.8, 0.6))
    rec = moved(gt, (0.03, -0.02, 0.01))
    plain = reconstruction_metrics(rec, gt, n_points=N)
    aligned = reconstruction_metrics(rec, gt, n_points=N, icp_threshold=0.1)
    floor = reconstruction_metrics(gt, gt, n_points=N)  # the sampling error alone
    assert plain.accuracy_m > 2 * floor.accuracy_m
    assert aligned.accuracy_m == pytest.approx(floor.accuracy_m, rel=0.1)
    np.testing.assert_allclose(np.asarray(aligned.icp_transform)[:3, 3], [-0.03, 0.02, -0.01],
                               atol=3e-3)


def test_distance_to_mesh_is_exact_for_a_plane() -> None:
    pts = np.array([[0.1, 0.2, 0.05], [-0.3, 0.1, -0.2], [0.9, 0.0, 0.0]])
    np.testing.assert_allclose(distance_to_mesh(pts, grid_plane(1.0)), [0.05, 0.2, 0.4],
                               atol=1e-6)


def test_bad_meshes_are_clear_errors() -> None:
    empty = TriangleMesh(vertices=np.zeros((0, 3)), faces=np.zeros((0, 3), dtype=np.int64))
    with pytest.raises(EvaluationError, match="rec.ply is empty"):
        check_mesh(empty, "rec.ply")
    nan = grid_plane(1.0, n=3)
    verts = nan.vertices.copy()
    verts[4, 1] = np.nan
    with pytest.raises(EvaluationError, match="rec.ply has 1 NaN"):
        check_mesh(TriangleMesh(vertices=verts, faces=nan.faces), "rec.ply")
    gt = box()
    with pytest.raises(EvaluationError, match="1e\\+03x the size of gt.ply"):
        check_same_units(scaled(gt, 1000.0), gt, ("rec.ply", "gt.ply"))
    assert check_same_units(scaled(gt, 0.8), gt, ("rec.ply", "gt.ply")) == pytest.approx(0.8)
