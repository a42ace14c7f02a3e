"""Marching cubes of analytic SDFs: geometry, orientation, chunking, colours, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from slamcore.errors import ConfigError, EvaluationError
from slamcore.mesh.colour import float_to_uint8, uint8_to_float
from slamcore.mesh.marching import extract_mesh, grid_shape

CENTER = np.array([0.03, -0.02, 0.01])
RADIUS = 0.5
BOUNDS = np.array([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
VOXEL = 0.04


def sphere_sdf(points: np.ndarray) -> np.ndarray:
    return np.linalg.norm(points - CENTER, axis=1) - RADIUS


def _triangles(mesh):
    v = mesh.vertices
    return v[mesh.faces[:, 0]], v[mesh.faces[:, 1]], v[mesh.faces[:, 2]]


def test_sphere_vertices_area_volume_and_outward_faces() -> None:
    mesh = extract_mesh(sphere_sdf, BOUNDS, VOXEL)
    assert mesh.vertices.dtype == np.float64 and mesh.faces.dtype == np.int64
    assert mesh.colors is None
    radial = np.linalg.norm(mesh.vertices - CENTER, axis=1) - RADIUS
    assert np.abs(radial).max() < VOXEL / 10
    a, b, c = _triangles(mesh)
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1).sum()
    volume = np.einsum("ij,ij->i", a - CENTER, np.cross(b - CENTER, c - CENTER)).sum() / 6
    assert area == pytest.approx(4 * np.pi * RADIUS**2, rel=0.01)
    assert volume == pytest.approx(4 / 3 * np.pi * RADIUS**3, rel=0.01)
    outward = np.einsum("ij,ij->i", cross, (a + b + c) / 3 - CENTER)
    assert np.all(outward > 0)  # counter-clockwise seen from free space (positive SDF)


def test_chunk_size_does_not_change_the_mesh_and_bounds_memory() -> None:
    sizes: list[int] = []

    def counted(points: np.ndarray) -> np.ndarray:
        sizes.append(len(points))
        return sphere_sdf(points)

    small = extract_mesh(counted, BOUNDS, 0.08, chunk=1000)
    assert max(sizes) == 1000 and sum(sizes) == np.prod(grid_shape(BOUNDS, 0.08))
    large = extract_mesh(sphere_sdf, BOUNDS, 0.08, chunk=1 << 20)
    np.testing.assert_array_equal(small.vertices, large.vertices)
    np.testing.assert_array_equal(small.faces, large.faces)


def test_vertex_colours_from_a_positional_colour_function() -> None:
    def colour(points: np.ndarray) -> np.ndarray:
        return (points - BOUNDS[0]) / (BOUNDS[1] - BOUNDS[0])

    mesh = extract_mesh(sphere_sdf, BOUNDS, 0.08, color_fn=colour)
    assert mesh.colors is not None and mesh.colors.dtype == np.uint8
    np.testing.assert_array_equal(mesh.colors, float_to_uint8(colour(mesh.vertices)))
    assert mesh.colors.min() < 80 and mesh.colors.max() > 175


def test_tensor_valued_callables_and_a_shifted_level() -> None:
    def torch_sdf(points: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(sphere_sdf(points)).requires_grad_(False)

    mesh = extract_mesh(torch_sdf, BOUNDS, 0.08, level=0.1)
    radial = np.linalg.norm(mesh.vertices - CENTER, axis=1)
    assert np.abs(radial - (RADIUS + 0.1)).max() < 0.08 / 10


def test_grid_covers_the_bounds_and_vertices_stay_in_world_metres() -> None:
    assert grid_shape(np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 0.3]]), 0.1) == (11, 6, 4)
    assert grid_shape(np.array([[0.0, 0.0, 0.0], [1.05, 1.0, 1.0]]), 0.1) == (12, 11, 11)
    bounds = np.array([[2.0, 3.0, -1.0], [3.0, 4.0, 0.0]])
    mesh = extract_mesh(lambda p: p[:, 0] - 2.5, bounds, 0.1)  # the plane x = 2.5
    np.testing.assert_allclose(mesh.vertices[:, 0], 2.5, atol=1e-9)
    assert mesh.vertices[:, 1].min() == pytest.approx(3.0)
    assert mesh.vertices[:, 1].max() == pytest.approx(4.0)


def test_no_surface_and_bad_input_raise_clear_errors() -> None:
    with pytest.raises(EvaluationError, match="no surface"):
        extract_mesh(lambda p: np.linalg.norm(p, axis=1) + 1.0, BOUNDS, 0.1)
    with pytest.raises(EvaluationError, match="non-finite"):
        extract_mesh(lambda p: np.full(len(p), np.nan), BOUNDS, 0.1)
    with pytest.raises(ConfigError, match="voxel_size"):
        extract_mesh(sphere_sdf, BOUNDS, 0.0)
    with pytest.raises(ConfigError, match="bounds"):
        extract_mesh(sphere_sdf, BOUNDS[::-1], 0.1)
    with pytest.raises(ConfigError, match="chunk"):
        extract_mesh(sphere_sdf, BOUNDS, 0.1, chunk=0)


def test_colour_conversions_round_trip() -> None:
    values = np.array([[0.0, 0.5, 1.0], [-0.2, 1.3, 0.25]])
    u8 = float_to_uint8(values)
    assert u8.tolist() == [[0, 128, 255], [0, 255, 64]]
    np.testing.assert_array_equal(float_to_uint8(uint8_to_float(u8)), u8)


def test_coslam_band_drops_faces_of_steep_spurious_crossings() -> None:
    """A true surface (the plane z = 0, |sdf| grows 1:1 away from it) and a spurious sign flip
    of a saturated field (sdf = +-1 either side of y = 0.5, as an untrained network outputs in
    space never observed): Co-SLAM's filter (all 8 cube corners |sdf| < band) keeps the first
    and drops the second."""

    def sdf(p: np.ndarray) -> np.ndarray:
        plane = p[:, 2]
        spurious = np.where(p[:, 1] > 0.5, 1.0, -1.0)
        return np.where(np.abs(plane) < 0.3, plane, np.where(p[:, 1] > 0.3, spurious, plane))

    everything = extract_mesh(sdf, BOUNDS, VOXEL)
    near_flip = np.abs(everything.vertices[:, 1] - 0.5) < VOXEL
    assert (near_flip & (np.abs(everything.vertices[:, 2]) > 0.4)).any()
    banded = extract_mesh(sdf, BOUNDS, VOXEL, band=0.3)
    assert np.abs(banded.vertices[:, 2]).max() < 1e-6  # only the plane is left
    corner = banded.vertices[banded.faces[:, 0]]
    edge1, edge2 = (banded.vertices[banded.faces[:, k]] - corner for k in (1, 2))
    area = 0.5 * np.linalg.norm(np.cross(edge1, edge2), axis=1).sum()
    assert area == pytest.approx(4.0, rel=0.05)  # the whole 2 x 2 m plane
    with pytest.raises(EvaluationError, match="no cube"):
        extract_mesh(lambda p: np.where(p[:, 0] > 0, 1.0, -1.0), BOUNDS, VOXEL, band=0.3)
