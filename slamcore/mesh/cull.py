"""Culling a mesh to what cameras saw (ray casting: slamcore.mesh.raycast; splitting long
edges: slamcore.mesh.faces).

Modes (as in Co-SLAM's evaluation): "none"; "frustum" keeps faces with a vertex inside some
camera frustum (in front, inside the image, within the depth range); "occlusion" additionally
requires that vertex not to be hidden, within a tolerance, behind the mesh itself or behind
the given sensor depth maps.

Occlusion by the mesh itself: a vertex is visible when a ray from the camera centre to it
meets no surface nearer than its depth minus the tolerance. A camera with more candidate
vertices than pixels decides most of them from the mesh's depth at the four pixel centres
around each vertex's projection instead (ray-cast once per pixel some vertex needs): hidden
when all four lie nearer than the vertex's depth minus the tolerance, visible when none does;
only a vertex between those cases (a silhouette, a surface seen at a grazing angle, a pixel
that sees nothing) gets its own ray. The verdict is the ray's, except where a hole or a rim
thinner than a pixel passes between the four pixel centres.

Convention: poses are c2w 4x4 in metres, OpenCV camera axes (x right, y down, z forward);
depth is z along the optical axis (ray directions have z = 1), 0 = no surface.
"""

from __future__ import annotations

import logging

import numpy as np
import open3d as o3d
from numpy.typing import NDArray

from slamcore.config.checks import choices
from slamcore.config.sections import CullMode
from slamcore.errors import ConfigError, DataError
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.faces import FaceFilter, keep_faces, subdivide, used_vertices
from slamcore.mesh.raycast import depth_at_pixels, project, raycasting_scene, to_camera

log = logging.getLogger(__name__)

CULL_MODES = choices(CullMode)


def _in_frustum(u: NDArray[np.float64], v: NDArray[np.float64], z: NDArray[np.float64],
                intr: Intrinsics, max_depth: float) -> NDArray[np.bool_]:
    inside = (z > 1e-6) & (u >= -0.5) & (u < intr.width - 0.5) & (v >= -0.5)
    inside &= v < intr.height - 0.5
    if max_depth > 0:
        inside &= z <= max_depth
    return inside


def _unoccluded(u: NDArray[np.float64], v: NDArray[np.float64], z: NDArray[np.float64],
                depth: NDArray[np.float32], tolerance: float) -> NDArray[np.bool_]:
    """Points not behind the sensor depth at their pixel; where the depth is invalid the
    sensor saw nothing. Shape: u, v, z (K,) of in-frustum points; depth (H, W)."""
    col = np.clip(np.rint(u).astype(np.int64), 0, depth.shape[1] - 1)
    row = np.clip(np.rint(v).astype(np.int64), 0, depth.shape[0] - 1)
    seen = depth[row, col].astype(np.float64)
    return (seen > 0) & (z <= seen + tolerance)


def subsample_cameras(n: int, max_cameras: int) -> NDArray[np.int64]:
    """At most `max_cameras` evenly spaced indices of range(n), first and last included."""
    if max_cameras <= 0 or n <= max_cameras:
        return np.arange(n, dtype=np.int64)
    return np.unique(np.linspace(0, n - 1, max_cameras).round().astype(np.int64))


def _check_inputs(mode: str, poses: NDArray[np.float64], depth_maps: NDArray | None,
                  intr: Intrinsics) -> None:
    if mode not in CULL_MODES:
        raise ConfigError(f"config key 'eval.cull': unknown culling '{mode}' "
                          f"(valid: {', '.join(CULL_MODES)})")
    if mode != "none" and (poses.ndim != 3 or poses.shape[1:] != (4, 4) or len(poses) == 0):
        raise DataError(f"culling needs camera poses of shape (N, 4, 4), got {poses.shape}")
    if depth_maps is not None and depth_maps.shape != (len(poses), intr.height, intr.width):
        raise DataError(f"depth maps {depth_maps.shape} do not match {len(poses)} cameras of "
                        f"{intr.width}x{intr.height}")


def _ray_to_each(scene: o3d.t.geometry.RaycastingScene, points: NDArray[np.float64],
                 c2w: NDArray[np.float64], z: NDArray[np.float64], tolerance: float
                 ) -> NDArray[np.bool_]:
    """Cast one ray from the camera centre towards each point (direction scaled so that t is
    depth along the optical axis); the point is visible when the first hit is not nearer than
    its depth minus `tolerance`. Shape: points (K, 3), z (K,) -> (K,)."""
    origin = c2w[:3, 3]
    dirs = (points - origin) / z[:, None]
    rays = np.concatenate([np.broadcast_to(origin, dirs.shape), dirs], axis=1)
    t_hit = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()  # type: ignore[call-overload]
    return t_hit >= z - tolerance


def _corner_keys(u: NDArray[np.float64], v: NDArray[np.float64], intr: Intrinsics
                 ) -> NDArray[np.int64]:
    """Row-major indices of the 2 x 2 pixel centres around each image point, clipped to the
    image. Shape: u, v (K,) -> (4, K)."""
    c0 = np.clip(np.floor(u).astype(np.int64), 0, intr.width - 1)
    r0 = np.clip(np.floor(v).astype(np.int64), 0, intr.height - 1)
    c1, r1 = np.minimum(c0 + 1, intr.width - 1), np.minimum(r0 + 1, intr.height - 1)
    return np.stack([r0 * intr.width + c0, r0 * intr.width + c1, r1 * intr.width + c0,
                     r1 * intr.width + c1])


def _unoccluded_by_mesh(scene: o3d.t.geometry.RaycastingScene, points: NDArray[np.float64],
                        c2w: NDArray[np.float64], intr: Intrinsics,
                        uvz: tuple[NDArray[np.float64], NDArray[np.float64],
                                   NDArray[np.float64]], tolerance: float,
                        ray_per_vertex: bool = False) -> tuple[NDArray[np.bool_], int]:
    """Points not hidden by the mesh (see the module docstring): with more points than pixels
    (and not `ray_per_vertex`) decided from the mesh's depth at the four pixel centres
    around each point's projection, with a ray of its own for each point those do not
    decide; else a ray each. Shape: points (K, 3), u, v, z (K,) -> (K,), and the number of
    points that got their own ray."""
    u, v, z = uvz
    if ray_per_vertex or len(points) < intr.height * intr.width:  # fewer rays than pixels
        return _ray_to_each(scene, points, c2w, z, tolerance), len(points)
    keys = _corner_keys(u, v, intr)
    corners = depth_at_pixels(scene, c2w, intr, keys.reshape(-1)).reshape(keys.shape)
    corners = corners.astype(np.float64)
    hit = (corners > 0).all(axis=0)
    visible = hit & (z <= corners.min(axis=0) + tolerance)
    undecided = np.flatnonzero(~visible & ~(hit & (z > corners.max(axis=0) + tolerance)))
    if len(undecided):
        visible[undecided] = _ray_to_each(scene, points[undecided], c2w, z[undecided],
                                          tolerance)
    return visible, len(undecided)


def visible_vertices(mesh: TriangleMesh, poses: NDArray[np.float64], intr: Intrinsics,
                     mode: str = "occlusion", depth_maps: NDArray[np.float32] | None = None,
                     max_depth: float = 0.0, tolerance: float = 0.03, max_cameras: int = 200,
                     ray_per_vertex: bool = False, occluder: TriangleMesh | None = None
                     ) -> NDArray[np.bool_]:
    """Which vertices some camera saw. Shape: poses (N, 4, 4) c2w, depth_maps (N, H, W) or
    None -> (V,) bool. Only a subsample of at most `max_cameras` cameras is used; without
    depth maps occlusion is tested against the mesh itself (module docstring), with
    `ray_per_vertex` by a ray to every candidate vertex in every camera (the reference). `occluder`
    is the same surface as `mesh` in fewer triangles (the mesh before `subdivide`), when
    there is one: the same depths, cast faster."""
    poses = np.asarray(poses, dtype=np.float64)
    _check_inputs(mode, poses, depth_maps, intr)
    seen = np.zeros(len(mesh.vertices), dtype=bool)
    if mode == "none":
        return ~seen
    scene = (raycasting_scene(occluder or mesh) if mode == "occlusion" and depth_maps is None
             else None)
    own_rays = tested = 0
    for k in subsample_cameras(len(poses), max_cameras):
        todo = np.nonzero(~seen)[0]
        u, v, z = project(mesh.vertices[todo], poses[k], intr)
        inside = _in_frustum(u, v, z, intr, max_depth)
        hit = np.nonzero(inside)[0]
        if mode == "occlusion" and scene is not None:
            inside[hit], n_rays = _unoccluded_by_mesh(scene, mesh.vertices[todo[hit]], poses[k],
                                                      intr, (u[hit], v[hit], z[hit]), tolerance,
                                                      ray_per_vertex)
            own_rays, tested = own_rays + n_rays, tested + len(hit)
        elif mode == "occlusion" and depth_maps is not None:
            inside[hit] = _unoccluded(u[hit], v[hit], z[hit], depth_maps[k], tolerance)
        seen[todo[inside]] = True
    if tested:
        log.debug("occlusion: %d of %d vertex tests needed a ray of their own", own_rays, tested)
    return seen


def in_some_frustum(poses: NDArray[np.float64], intr: Intrinsics, max_depth: float = 0.0,
                    margin_px: float = 2.0) -> FaceFilter:
    """A face filter for `subdivide`: False for a triangle that lies wholly outside the
    frustum of every camera (all three corners beyond one of its planes: behind the camera,
    beyond an image edge widened by `margin_px`, or beyond `max_depth` when positive).
    Every part of such a triangle lies outside too, so no vertex of its subdivision is seen,
    and it cannot hide anything a camera sees (a ray to a seen point stays in the frustum).

    Shape: poses (N, 4, 4) c2w; the filter maps (V, 3), (K, 3) faces -> (K,).
    """
    lo_u, hi_u = -0.5 - margin_px - intr.cx, intr.width - 0.5 + margin_px - intr.cx
    lo_v, hi_v = -0.5 - margin_px - intr.cy, intr.height - 0.5 + margin_px - intr.cy

    def outcodes(points: NDArray[np.float64], c2w: NDArray[np.float64]) -> NDArray[np.int64]:
        x, y, z = to_camera(points, c2w)  # the planes through the centre: u - cx = fx x / z
        code = (z <= 0).astype(np.int64)
        code |= (intr.fx * x < lo_u * z) << 1 | (intr.fx * x > hi_u * z) << 2
        code |= (intr.fy * y < lo_v * z) << 3 | (intr.fy * y > hi_v * z) << 4
        if max_depth > 0:
            code |= (z > max_depth).astype(np.int64) << 5
        return code

    def keep(verts: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.bool_]:
        used = used_vertices(faces, len(verts))
        local = np.zeros(len(verts), dtype=np.int64)
        local[used] = np.arange(len(used))
        local = local[faces]
        kept = np.zeros(len(faces), dtype=bool)
        for c2w in poses:
            todo = np.flatnonzero(~kept)
            if not len(todo):
                break
            code = outcodes(verts[used], c2w)[local[todo]]
            kept[todo] = (code[:, 0] & code[:, 1] & code[:, 2]) == 0
        return kept

    return keep


def cull_mesh(mesh: TriangleMesh, poses: NDArray[np.float64], intr: Intrinsics,
              mode: str = "occlusion", depth_maps: NDArray[np.float32] | None = None,
              max_depth: float = 0.0, tolerance: float = 0.03, max_cameras: int = 200,
              max_edge: float = 0.0) -> TriangleMesh:
    """Keep the faces with at least one vertex seen by some camera (see `visible_vertices`),
    after splitting triangles longer than `max_edge` metres (0 = no splitting).

    Shape: poses (N, 4, 4) c2w; depth_maps (N, H, W) metres or None.
    """
    _check_inputs(mode, np.asarray(poses), depth_maps, intr)
    if mode == "none":
        return mesh
    whole = mesh
    if max_edge > 0:
        cams = np.asarray(poses, dtype=np.float64)[subsample_cameras(len(poses), max_cameras)]
        mesh = subdivide(mesh, max_edge, in_some_frustum(cams, intr, max_depth))
    seen = visible_vertices(mesh, poses, intr, mode, depth_maps, max_depth, tolerance,
                            max_cameras, occluder=whole)
    culled = keep_faces(mesh, seen[mesh.faces].any(axis=1))  # type: ignore[arg-type]
    log.info("culled mesh (%s, %d cameras): kept %d of %d faces", mode,
             len(subsample_cameras(len(poses), max_cameras)), len(culled.faces), len(mesh.faces))
    return culled
