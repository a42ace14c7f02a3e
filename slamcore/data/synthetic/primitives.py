"""Closed triangle-mesh primitives (boxes, cylinders, ramps) and their assembly into one mesh.

Convention: world frame z-up, metres; faces counter-clockwise seen from outside, so every
primitive is a closed, consistently wound solid with outward normals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

# Box corners indexed by bits (x, y, z) = (i & 1, i >> 1 & 1, i >> 2 & 1); two triangles per face.
_BOX_FACES = np.array(
    [
        [0, 2, 3], [0, 3, 1],  # z min (normal -z)
        [4, 5, 7], [4, 7, 6],  # z max
        [0, 1, 5], [0, 5, 4],  # y min
        [2, 6, 7], [2, 7, 3],  # y max
        [0, 4, 6], [0, 6, 2],  # x min
        [1, 3, 7], [1, 7, 5],  # x max
    ],
    dtype=np.int64,
)


@dataclass(frozen=True)
class Part:
    """One closed solid with one material.

    Shape: vertices (V, 3) float64, faces (F, 3) int64.
    """

    vertices: F64
    faces: I64
    material: int


def yaw_about(points: F64, centre_xy: tuple[float, float], yaw: float) -> F64:
    """Rotate points by `yaw` radians about the vertical axis through `centre_xy`."""
    if yaw == 0.0:
        return points
    c, s = np.cos(yaw), np.sin(yaw)
    out = points.copy()
    dx, dy = points[:, 0] - centre_xy[0], points[:, 1] - centre_xy[1]
    out[:, 0] = centre_xy[0] + c * dx - s * dy
    out[:, 1] = centre_xy[1] + s * dx + c * dy
    return out


def box(lo: tuple[float, float, float], hi: tuple[float, float, float], material: int,
        yaw: float = 0.0) -> Part:
    """Axis-aligned box [lo, hi] (12 triangles), optionally turned by `yaw` about its centre."""
    lo_a, hi_a = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    idx = np.arange(8)
    bits = np.stack([idx & 1, (idx >> 1) & 1, (idx >> 2) & 1], axis=1).astype(bool)
    verts = np.where(bits, hi_a, lo_a)
    centre = (float(lo_a[0] + hi_a[0]) / 2, float(lo_a[1] + hi_a[1]) / 2)
    return Part(yaw_about(verts, centre, yaw), _BOX_FACES.copy(), material)


def cylinder(centre_xy: tuple[float, float], z0: float, z1: float, radius: float,
             material: int, segments: int = 16) -> Part:
    """Vertical closed cylinder (prism with `segments` sides and fan-triangulated caps)."""
    ang = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([centre_xy[0] + radius * np.cos(ang), centre_xy[1] + radius * np.sin(ang)], 1)
    bottom = np.column_stack([ring, np.full(segments, z0)])
    top = np.column_stack([ring, np.full(segments, z1)])
    centres = np.array([[centre_xy[0], centre_xy[1], z0], [centre_xy[0], centre_xy[1], z1]])
    verts = np.concatenate([bottom, top, centres])
    i = np.arange(segments)
    j = (i + 1) % segments
    cb, ct = 2 * segments, 2 * segments + 1
    side = np.concatenate([np.stack([i, j, j + segments], 1),
                           np.stack([i, j + segments, i + segments], 1)])
    caps = np.concatenate([np.stack([np.full(segments, cb), j, i], 1),
                           np.stack([np.full(segments, ct), i + segments, j + segments], 1)])
    return Part(verts, np.concatenate([side, caps]).astype(np.int64), material)


def ramp(lo: tuple[float, float, float], hi: tuple[float, float, float], material: int,
         yaw: float = 0.0) -> Part:
    """Wedge in the box [lo, hi] rising along +x from height lo.z to hi.z (8 triangles).

    The rectangle x = hi.x is the vertical back face; `yaw` turns it about its centre.
    """
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    verts = np.array([
        [x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],  # bottom rectangle
        [x1, y0, z1], [x1, y1, z1],                              # top edge above x1
    ], dtype=np.float64)
    faces = np.array([
        [0, 2, 1], [0, 3, 2],  # bottom (-z)
        [1, 2, 5], [1, 5, 4],  # back (+x)
        [0, 4, 5], [0, 5, 3],  # slope
        [0, 1, 4],             # side y0 (-y)
        [3, 5, 2],             # side y1 (+y)
    ], dtype=np.int64)
    centre = ((x0 + x1) / 2, (y0 + y1) / 2)
    return Part(yaw_about(verts, centre, yaw), faces, material)


def assemble(parts: list[Part]) -> tuple[F64, I64, I64]:
    """Concatenate parts (no vertex is shared between parts).

    Shape: -> vertices (V, 3), faces (F, 3), face materials (F,).
    Convention: vertices are rounded to float32 precision, the precision the ray caster uses,
    so the stored ground-truth mesh is exactly the rendered one.
    """
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts])
    verts = np.concatenate([p.vertices for p in parts]).astype(np.float32).astype(np.float64)
    faces = np.concatenate([p.faces + off for p, off in zip(parts, offsets[:-1])])
    mats = np.concatenate([np.full(len(p.faces), p.material, dtype=np.int64) for p in parts])
    return verts, faces.astype(np.int64), mats


def face_normals(vertices: F64, faces: I64) -> F64:
    """Unit outward normals of the faces. Shape: (V, 3), (F, 3) -> (F, 3)."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    return n / np.linalg.norm(n, axis=1, keepdims=True)
