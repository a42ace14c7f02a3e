"""Face-level operations on triangle meshes: the sub-mesh of selected faces, edge lengths, and
subdivision of long edges (culling splits large triangles so that a face is kept or dropped
by what cameras saw of it, not whole).

Convention: vertices in metres; faces index vertices.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from slamcore.errors import ConfigError
from slamcore.geometry.meshdata import TriangleMesh


def used_vertices(faces: NDArray[np.int64], n_vertices: int) -> NDArray[np.int64]:
    """The sorted indices of the vertices some face uses (np.unique(faces), in O(V + F)).
    Shape: faces (F, 3) -> (U,)."""
    used = np.zeros(n_vertices, dtype=bool)
    used[faces] = True
    return np.flatnonzero(used)


def keep_faces(mesh: TriangleMesh, face_mask: NDArray[np.bool_]) -> TriangleMesh:
    """The sub-mesh of the selected faces, unused vertices dropped. Shape: face_mask (F,)."""
    faces = mesh.faces[face_mask]
    used = used_vertices(faces, len(mesh.vertices))
    remap = np.full(len(mesh.vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    colors = None if mesh.colors is None else mesh.colors[used]
    return TriangleMesh(vertices=mesh.vertices[used], faces=remap[faces], colors=colors)


FaceFilter = Callable[[NDArray[np.float64], NDArray[np.int64]], NDArray[np.bool_]]


def longest_edges_squared(vertices: NDArray[np.float64], faces: NDArray[np.int64]
                          ) -> NDArray[np.float64]:
    """Each face's longest edge, squared. Shape: vertices (V, 3), faces (F, 3) -> (F,)."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return np.maximum(np.maximum(((b - a) ** 2).sum(1), ((c - b) ** 2).sum(1)),
                      ((a - c) ** 2).sum(1))


def subdivide(mesh: TriangleMesh, max_edge: float, keep: FaceFilter | None = None
              ) -> TriangleMesh:
    """Split every triangle with an edge longer than `max_edge` (metres) into four at its edge
    midpoints, repeatedly, so culling by vertices is exact to that size (a ground-truth floor
    made of two 10 m triangles would otherwise be kept or dropped whole). Triangles split in
    the same round share the midpoints of their common edges; a neighbour split in another
    round, or not at all, leaves a T-junction (harmless for sampling and culling). Faces come
    out in rounds: the input's short ones first, then the short ones of each split.

    `keep(vertices, faces)` (optional) says which of the triangles about to be split to keep
    at all; the others are dropped unsplit, with their vertices (with a test that holds for
    every part of a triangle, e.g. `in_some_frustum`, culling keeps the same faces, in the
    same order)."""
    if max_edge <= 0:
        raise ConfigError(f"subdivision edge length must be positive, got {max_edge}")
    verts, todo, done = mesh.vertices, mesh.faces, []
    cols = None if mesh.colors is None else mesh.colors.astype(np.float64)
    while len(todo):
        big = longest_edges_squared(verts, todo) > max_edge**2
        if keep is not None and big.any():
            stay = np.ones(len(todo), dtype=bool)
            stay[np.flatnonzero(big)[~keep(verts, todo[big])]] = False
            todo, big = todo[stay], big[stay]
        done.append(todo[~big])
        f = todo[big]
        ends, m = _edge_midpoints(f, len(verts))  # m: midpoint of edge (i, i+1)
        todo = np.concatenate([np.stack([f[:, 0], m[:, 0], m[:, 2]], 1),
                               np.stack([m[:, 0], f[:, 1], m[:, 1]], 1),
                               np.stack([m[:, 2], m[:, 1], f[:, 2]], 1), m])
        verts = np.concatenate([verts, (verts[ends[:, 0]] + verts[ends[:, 1]]) / 2])
        if cols is not None:
            cols = np.concatenate([cols, (cols[ends[:, 0]] + cols[ends[:, 1]]) / 2])
    colors = None if cols is None else np.rint(cols).astype(np.uint8)
    out = TriangleMesh(vertices=verts, faces=np.concatenate(done), colors=colors)
    return out if keep is None else keep_faces(out, np.ones(len(out.faces), dtype=bool))


def _edge_midpoints(faces: NDArray[np.int64], n_vertices: int
                    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The distinct edges of `faces` (edge k of a face joins its corners k and k + 1) and the
    index each face's edge midpoint gets when the midpoints are appended after `n_vertices`
    in edge order (two split faces sharing an edge share its midpoint).

    Shape: faces (K, 3) -> ends (E, 2) vertex pairs, midpoint indices (K, 3).
    """
    nxt = np.roll(faces, -1, axis=1)
    key = np.minimum(faces, nxt) * n_vertices + np.maximum(faces, nxt)
    unique, inverse = np.unique(key.reshape(-1), return_inverse=True)
    ends = np.stack([unique // n_vertices, unique % n_vertices], axis=1)
    return ends, n_vertices + inverse.reshape(faces.shape)
