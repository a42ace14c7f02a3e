"""Occlusion culling against an analytic oracle: a box room seen from inside with a cube
floating in it, whose shadow on the walls and hidden faces are known in closed form."""

from __future__ import annotations

import logging
import re

import numpy as np
import pytest

from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.cull import visible_vertices
from slamcore.mesh.faces import subdivide
from slamcore.mesh.raycast import project
from tests.eval.eval_meshes import box, room

#: Few pixels for the mesh's vertices, so that each camera has more candidate vertices than
#: pixels and culling decides by the depth look-up (module docstring of slamcore.mesh.cull).
INTR = Intrinsics(width=64, height=48, fx=48.0, fy=48.0, cx=31.5, cy=23.5)
CUBE_LO, CUBE_HI = np.array([0.0, 0.2, 0.7]), np.array([0.6, 0.8, 1.3])
TOL = 0.03


def _merge(a: TriangleMesh, b: TriangleMesh) -> TriangleMesh:
    return TriangleMesh(vertices=np.concatenate([a.vertices, b.vertices]),
                        faces=np.concatenate([a.faces, b.faces + len(a.vertices)]))


def scene() -> TriangleMesh:
    """The room (4 x 3 x 2.5 m, floor at z = 0) and the cube, split to 10 cm edges."""
    return subdivide(_merge(room(subdivisions=0), box(tuple(CUBE_LO), tuple(CUBE_HI))), 0.1)


def cameras() -> np.ndarray:
    """Three cameras at (0, -1, 1.2) m looking along +y, turned 0 and +-35 degrees about
    world z (OpenCV axes: x right, y down = world -z). Shape: (3, 4, 4) c2w."""
    poses = []
    for yaw in np.radians([0.0, 35.0, -35.0]):
        fwd = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
        right = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        pose = np.eye(4)
        pose[:3, :3] = np.stack([right, [0.0, 0.0, -1.0], fwd], axis=1)
        pose[:3, 3] = [0.0, -1.0, 1.2]
        poses.append(pose)
    return np.stack(poses)


def _blocked_by_cube(origin: np.ndarray, points: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Whether the segment from `origin` to each point enters the cube at a depth nearer
    than the point's minus the tolerance (slab test). Shape: points (N, 3), z (N,) -> (N,)."""
    d = points - origin
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (CUBE_LO - origin) / d, (CUBE_HI - origin) / d
    t1 = np.where(d == 0, np.where((origin >= CUBE_LO) & (origin <= CUBE_HI), -np.inf, np.inf),
                  t1)
    t2 = np.where(d == 0, np.where((origin >= CUBE_LO) & (origin <= CUBE_HI), np.inf, -np.inf),
                  t2)
    t_in = np.minimum(t1, t2).max(axis=1)
    t_out = np.maximum(t1, t2).min(axis=1)
    return (t_in <= t_out) & (t_out > 0) & (t_in * z < z - TOL)


def _oracle_one(points: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """Seen by camera `c2w`: inside the image and not behind the cube (the room, convex and
    seen from inside, hides nothing of itself). Shape: points (N, 3) -> (N,)."""
    u, v, z = project(points, c2w, INTR)
    inside = (z > 1e-6) & (u >= -0.5) & (u < INTR.width - 0.5) & (v >= -0.5)
    inside &= v < INTR.height - 0.5
    return inside & ~_blocked_by_cube(c2w[:3, 3], points, z)


def oracle(points: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(seen by some camera, clear): a vertex is clear when the answer is the same at the
    points one pixel around it at its depth in every camera (away from silhouettes and the
    image border, where pixel sampling may honestly differ). Shape: (N, 3) -> (N,), (N,)."""
    seen, clear = np.zeros(len(points), bool), np.ones(len(points), bool)
    for c2w in poses:
        here = _oracle_one(points, c2w)
        u, v, z = project(points, c2w, INTR)
        for du in (-1.0, 0.0, 1.0):
            for dv in (-1.0, 0.0, 1.0):
                cam = np.stack([(u + du - INTR.cx) / INTR.fx * z,
                                (v + dv - INTR.cy) / INTR.fy * z, z], axis=1)
                moved = cam @ c2w[:3, :3].T + c2w[:3, 3]
                clear &= _oracle_one(moved, c2w) == here
        seen |= here
    return seen, clear


@pytest.mark.parametrize("reference", [False, True], ids=["depth lookup", "ray per vertex"])
def test_occlusion_culling_matches_the_analytic_visibility(
        reference: bool, caplog: pytest.LogCaptureFixture) -> None:
    mesh, poses = scene(), cameras()
    truth, clear = oracle(mesh.vertices, poses)
    with caplog.at_level(logging.DEBUG, logger="slamcore.mesh.cull"):
        got = visible_vertices(mesh, poses, INTR, "occlusion", tolerance=TOL,
                               ray_per_vertex=reference)
    assert clear.mean() > 0.85 and 0.2 < truth.mean() < 0.9  # the test sees both verdicts
    own, tests = map(int, re.findall(r"occlusion: (\d+) of (\d+)", caplog.text)[0])
    assert own == tests if reference else own < 0.5 * tests  # the look-up decided most
    np.testing.assert_array_equal(got[clear], truth[clear])
    # the cube hides a shadow on the far wall and its own back faces
    hidden_wall = clear & ~truth & (np.abs(mesh.vertices[:, 1] - 1.5) < 1e-9)
    assert hidden_wall.sum() > 50


def test_depth_lookup_keeps_the_faces_the_ray_per_vertex_keeps() -> None:
    mesh, poses = scene(), cameras()
    fast = visible_vertices(mesh, poses, INTR, "occlusion", tolerance=TOL)
    ref = visible_vertices(mesh, poses, INTR, "occlusion", tolerance=TOL, ray_per_vertex=True)
    differ = fast[mesh.faces].any(axis=1) != ref[mesh.faces].any(axis=1)
    assert differ.mean() < 1e-3
