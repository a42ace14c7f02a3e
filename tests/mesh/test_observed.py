"""Meshing only near observations: the observed mask and masked marching cubes."""

from __future__ import annotations

import numpy as np

from slamcore.mesh.marching import extract_mesh, grid_shape
from slamcore.mesh.observed import observed_mask

BOUNDS = np.array([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])


def two_spheres(points: np.ndarray) -> np.ndarray:
    """Union of spheres of radius 0.3 at x = -0.5 and x = +0.5 (positive outside)."""
    a = np.linalg.norm(points - [-0.5, 0, 0], axis=1) - 0.3
    b = np.linalg.norm(points - [0.5, 0, 0], axis=1) - 0.3
    return np.minimum(a, b)


def test_mask_marks_points_near_observations_only() -> None:
    shape = grid_shape(BOUNDS, 0.05)
    mask = observed_mask(np.array([[0.0, 0.0, 0.0]]), BOUNDS[0], 0.05, shape, radius=0.2)
    ijk = np.stack(np.nonzero(mask), axis=-1) * 0.05 + BOUNDS[0]
    assert mask.any()
    assert np.abs(ijk).max() <= 0.4 + 1e-9  # one dilated coarse cell around the point
    assert mask[20, 20, 20]  # the grid point at the observation


def test_masked_mesh_keeps_the_observed_sphere_and_drops_the_other() -> None:
    # observations: points on the +x sphere only
    rng = np.random.default_rng(0)
    d = rng.normal(size=(2000, 3))
    seen = np.array([0.5, 0, 0]) + 0.3 * d / np.linalg.norm(d, axis=1, keepdims=True)
    shape = grid_shape(BOUNDS, 0.04)
    mask = observed_mask(seen, BOUNDS[0], 0.04, shape, radius=0.1)
    full = extract_mesh(two_spheres, BOUNDS, 0.04)
    part = extract_mesh(two_spheres, BOUNDS, 0.04, mask=mask)
    assert (full.vertices[:, 0] < 0).any() and (full.vertices[:, 0] > 0).any()
    assert (part.vertices[:, 0] > 0.1).all()
    right = full.vertices[full.vertices[:, 0] > 0]
    assert len(part.vertices) == len(right)  # the observed sphere is meshed whole
    assert np.allclose(np.linalg.norm(part.vertices - [0.5, 0, 0], axis=1), 0.3, atol=0.01)
