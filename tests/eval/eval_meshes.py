"""Small analytic meshes shared by the evaluation tests."""

from __future__ import annotations

import numpy as np

from slamcore.geometry.meshdata import TriangleMesh


def grid_plane(size: float = 1.0, n: int = 21, z: float = 0.0) -> TriangleMesh:
    """A size x size square in the plane z, centred on the z axis, n x n vertices."""
    g = np.linspace(-size / 2, size / 2, n)
    x, y = np.meshgrid(g, g)
    verts = np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                            np.stack([b, d, c], -1).reshape(-1, 3)])
    return TriangleMesh(vertices=verts, faces=faces)


def box(lo: tuple[float, float, float] = (0, 0, 0), hi: tuple[float, float, float] = (1, 1, 1)
        ) -> TriangleMesh:
    """A closed axis-aligned box of 12 triangles, faces wound outwards."""
    lo_, hi_ = np.asarray(lo, float), np.asarray(hi, float)
    corners = np.array([[(hi_ if (i >> k) & 1 else lo_)[k] for k in range(3)] for i in range(8)])
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    faces = [f for a, b, c, d in quads for f in ((a, b, c), (a, c, d))]
    return TriangleMesh(vertices=corners, faces=np.asarray(faces, dtype=np.int64))


def moved(mesh: TriangleMesh, offset: tuple[float, float, float]) -> TriangleMesh:
    return TriangleMesh(vertices=mesh.vertices + np.asarray(offset), faces=mesh.faces,
                        colors=mesh.colors)


def scaled(mesh: TriangleMesh, factor: float) -> TriangleMesh:
    return TriangleMesh(vertices=mesh.vertices * factor, faces=mesh.faces, colors=mesh.colors)


def room(extents: tuple[float, float, float] = (4.0, 3.0, 2.5), subdivisions: int = 3
         ) -> TriangleMesh:
    """A closed box room with floor at z = 0, centred on the z axis, finely triangulated."""
    import trimesh

    m = trimesh.creation.box(extents=extents)
    for _ in range(subdivisions):
        m = m.subdivide()
    verts = np.asarray(m.vertices, dtype=np.float64) + [0.0, 0.0, extents[2] / 2]
    return TriangleMesh(vertices=verts, faces=np.asarray(m.faces, dtype=np.int64))
