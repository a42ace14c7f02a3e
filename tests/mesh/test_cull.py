"""Mesh culling to camera frusta and visibility, and ray-cast depth."""

from __future__ import annotations

import numpy as np
import pytest

from slamcore.errors import ConfigError, DataError
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.cull import cull_mesh, visible_vertices
from slamcore.mesh.faces import subdivide
from slamcore.mesh.raycast import project, ray_depth, raycasting_scene, render_depth
from tests.conftest import DATA

INTR = Intrinsics(width=100, height=80, fx=100.0, fy=100.0, cx=49.5, cy=39.5)


def plane(half: float, z: float, n: int = 41) -> TriangleMesh:
    """A square grid at depth z facing the camera at the origin."""
    g = np.linspace(-half, half, n)
    x, y = np.meshgrid(g, g)
    verts = np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    faces = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3),
                            np.stack([b, c, d], -1).reshape(-1, 3)])
    return TriangleMesh(vertices=verts, faces=faces)


def merge(*meshes: TriangleMesh) -> TriangleMesh:
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return TriangleMesh(vertices=np.concatenate([m.vertices for m in meshes]),
                        faces=np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]))


EYE = np.eye(4)[None]


def test_render_depth_of_a_fronto_parallel_plane_is_its_distance() -> None:
    depth = next(render_depth(plane(5.0, 2.0), EYE, INTR))
    assert depth.shape == (80, 100)
    np.testing.assert_allclose(depth, 2.0, rtol=1e-5)
    # a camera looking away sees nothing
    back = np.diag([-1.0, 1.0, -1.0, 1.0])[None]
    assert not next(render_depth(plane(5.0, 2.0), back, INTR)).any()


def test_frustum_keeps_exactly_the_faces_with_a_vertex_in_view() -> None:
    mesh = plane(4.0, 2.0)
    culled = cull_mesh(mesh, EYE, INTR, mode="frustum")
    u, v, z = project(mesh.vertices, EYE[0], INTR)
    inside = (u >= -0.5) & (u < 99.5) & (v >= -0.5) & (v < 79.5) & (z > 0)
    expected = inside[mesh.faces].any(axis=1).sum()
    assert len(culled.faces) == expected
    # the view spans x in +-1 m and y in +-0.8 m at 2 m: kept vertices lie within one grid step
    step = 8.0 / 40
    assert np.abs(culled.vertices[:, 0]).max() <= 1.0 + step + 1e-9
    assert np.abs(culled.vertices[:, 1]).max() <= 0.8 + step + 1e-9
    assert 0 < len(culled.faces) < len(mesh.faces)


def test_occlusion_removes_what_hides_behind_a_nearer_surface() -> None:
    near, far = plane(0.3, 1.0, 11), plane(0.7, 2.0, 41)
    mesh = merge(near, far)
    frustum = visible_vertices(mesh, EYE, INTR, mode="frustum")
    occl = visible_vertices(mesh, EYE, INTR, mode="occlusion")
    assert frustum.all()  # everything is in view
    far_seen = occl[len(near.vertices):]
    fv = far.vertices
    shadow = (np.abs(fv[:, 0]) < 0.55) & (np.abs(fv[:, 1]) < 0.55)  # behind the near plane
    outside = (np.abs(fv[:, 0]) > 0.65) | (np.abs(fv[:, 1]) > 0.65)
    assert not far_seen[shadow].any()
    assert far_seen[outside].all()
    assert occl[: len(near.vertices)].all()


def test_sensor_depth_maps_give_the_same_visibility_as_rendered_depth() -> None:
    mesh = merge(plane(0.3, 1.0, 11), plane(0.7, 2.0, 41))
    depth = np.stack(list(render_depth(mesh, EYE, INTR)))
    a = visible_vertices(mesh, EYE, INTR, mode="occlusion")
    b = visible_vertices(mesh, EYE, INTR, mode="occlusion", depth_maps=depth)
    differ = np.nonzero(a != b)[0]
    # they differ only on the silhouette of the far plane (a pixel just beyond its edge)
    assert np.all(np.abs(mesh.vertices[differ, :2]).max(axis=1) > 0.7 - 1e-9)
    # without any valid sensor depth nothing was seen
    none = visible_vertices(mesh, EYE, INTR, mode="occlusion", depth_maps=np.zeros_like(depth))
    assert not none.any()


def test_max_depth_and_camera_subsampling() -> None:
    mesh = merge(plane(0.3, 1.0, 11), plane(0.7, 2.0, 41))
    seen = visible_vertices(mesh, EYE, INTR, mode="frustum", max_depth=1.5)
    assert seen[:121].all() and not seen[121:].any()
    # many cameras, only a subsample used: a camera turned away adds nothing
    poses = np.repeat(EYE, 50, axis=0)
    assert visible_vertices(mesh, poses, INTR, mode="frustum", max_cameras=5).all()


def test_none_keeps_the_mesh_and_bad_inputs_are_errors() -> None:
    mesh = plane(1.0, 2.0, 5)
    assert cull_mesh(mesh, EYE, INTR, mode="none") is mesh
    with pytest.raises(ConfigError, match="valid: none, frustum, occlusion"):
        cull_mesh(mesh, EYE, INTR, mode="sideways")
    with pytest.raises(DataError, match="poses"):
        cull_mesh(mesh, np.eye(4), INTR, mode="frustum")
    with pytest.raises(DataError, match="poses"):  # before any splitting
        cull_mesh(mesh, np.eye(4), INTR, mode="occlusion", max_edge=0.1)
    with pytest.raises(DataError, match="depth maps"):
        visible_vertices(mesh, EYE, INTR, mode="occlusion", depth_maps=np.zeros((1, 5, 5), np.float32))


def test_real_replica_mesh_occlusion_is_a_subset_of_frustum() -> None:

    from slamcore.formats.ply import read_ply
    from slamcore.formats.trajectory import read_matrix_rows

    data = DATA
    data = data / "replica_office0_4frames"
    if not (data / "office0_mesh.ply").exists():
        pytest.skip("shared Replica data not present")
    mesh = read_ply(data / "office0_mesh.ply")
    poses = read_matrix_rows(data / "office0" / "traj.txt")
    intr = Intrinsics(width=1200, height=680, fx=600.0, fy=600.0, cx=599.5, cy=339.5)
    frustum = visible_vertices(mesh, poses, intr, mode="frustum", max_cameras=50)
    occl = visible_vertices(mesh, poses, intr, mode="occlusion", max_cameras=50)
    assert not (occl & ~frustum).any()
    assert 0.3 < occl.mean() < frustum.mean() < 1.0
    # a looser tolerance can only reveal more
    loose = visible_vertices(mesh, poses, intr, mode="occlusion", max_cameras=50, tolerance=0.5)
    assert not (occl & ~loose).any()


def _area(mesh: TriangleMesh) -> float:
    tri = mesh.vertices[mesh.faces]
    return float(np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                axis=1).sum() / 2)


def test_subdivision_keeps_the_surface_and_bounds_edges() -> None:
    floor = TriangleMesh(vertices=np.array([[-5.0, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]]),
                         faces=np.array([[0, 1, 2], [0, 2, 3]]),
                         colors=np.full((4, 3), 200, dtype=np.uint8))
    fine = subdivide(floor, 0.5)
    tri = fine.vertices[fine.faces]
    edges = np.linalg.norm(tri - np.roll(tri, -1, axis=1), axis=2)
    assert edges.max() <= 0.5 and len(fine.faces) > 400
    assert _area(fine) == pytest.approx(100.0)
    assert np.all(fine.vertices[:, 2] == 0.0) and np.all(fine.colors == 200)


def test_culling_a_huge_floor_keeps_only_the_seen_patch() -> None:
    # two 10 m triangles; a camera 1 m above the floor looking straight down sees ~1.3 x 1 m
    floor = TriangleMesh(vertices=np.array([[-5.0, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]]),
                         faces=np.array([[0, 1, 2], [0, 2, 3]]))
    down = np.eye(4)
    down[:3, :3] = np.diag([1.0, -1.0, -1.0])  # camera z looks along world -z
    down[:3, 3] = [0.0, 0.0, 1.0]
    intr = Intrinsics(width=64, height=48, fx=48.0, fy=48.0, cx=31.5, cy=23.5)
    whole = cull_mesh(floor, down[None], intr, "frustum")
    patch = cull_mesh(floor, down[None], intr, "frustum", max_edge=0.05)
    assert _area(whole) == 0.0  # no corner is in view: a vertex-based cull drops the floor
    seen = (64 / 48) * (48 / 48)  # footprint of the image at 1 m
    assert seen < _area(patch) < seen + 0.5


def test_splitting_only_triangles_in_view_keeps_the_same_faces_in_the_same_order() -> None:
    from slamcore.mesh.faces import keep_faces

    # a floor of two 10 m triangles and a wall behind the camera, seen by two cameras
    # looking down at different spots: only the parts in view are split, to the same result
    floor = TriangleMesh(vertices=np.array([[-5.0, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0],
                                            [-5, -5, 3], [5, -5, 3]]),
                         faces=np.array([[0, 1, 2], [0, 2, 3], [0, 1, 5], [0, 5, 4]]),
                         colors=np.arange(18, dtype=np.uint8).reshape(6, 3) * 10)
    poses = np.repeat(np.eye(4)[None], 2, axis=0)
    poses[:, :3, :3] = np.diag([1.0, -1.0, -1.0])
    poses[:, :3, 3] = [[0.0, 0.0, 1.0], [2.0, 1.0, 1.5]]
    intr = Intrinsics(width=64, height=48, fx=48.0, fy=48.0, cx=31.5, cy=23.5)
    whole = subdivide(floor, 0.1)
    seen = visible_vertices(whole, poses, intr, "occlusion")
    want = keep_faces(whole, np.any(seen[whole.faces], axis=1))
    got = cull_mesh(floor, poses, intr, "occlusion", max_edge=0.1)
    assert 0 < len(got.faces) < len(whole.faces) / 20
    np.testing.assert_array_equal(got.vertices, want.vertices)
    np.testing.assert_array_equal(got.faces, want.faces)
    np.testing.assert_array_equal(got.colors, want.colors)


def test_a_scene_is_built_once_per_mesh_and_never_shared_with_another() -> None:
    mesh = plane(1.0, 0.0, n=3)
    recoloured = TriangleMesh(vertices=mesh.vertices, faces=mesh.faces,
                              colors=np.zeros(mesh.vertices.shape, np.uint8))
    moved = TriangleMesh(vertices=mesh.vertices + [0.0, 0.0, 5.0], faces=mesh.faces)
    scene = raycasting_scene(mesh)
    assert raycasting_scene(recoloured) is scene  # the same arrays: the same surface
    assert raycasting_scene(moved) is not scene
    down = np.array([[0.0, 0.0, 10.0, 0.0, 0.0, -1.0]], np.float32)
    assert ray_depth(raycasting_scene(moved), down)[0] == pytest.approx(5.0, abs=1e-5)
    assert ray_depth(raycasting_scene(mesh), down)[0] == pytest.approx(10.0, abs=1e-5)
