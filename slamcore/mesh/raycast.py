"""Ray casting a mesh (Open3D `RaycastingScene`, no display needed): the scene (cached for the
last few meshes), every pixel's ray, first-hit depth along rays and whole depth images, and
the projection of world points into a camera.

Convention: poses are c2w 4x4 in metres, OpenCV camera axes (x right, y down, z forward);
depth is z along the optical axis (ray directions have z = 1), 0 = no surface.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator

import numpy as np
import open3d as o3d
from numpy.typing import NDArray

from slamcore.geometry.intrinsics import Intrinsics, camera_directions, directions
from slamcore.geometry.meshdata import TriangleMesh

#: The last few scenes built, with the vertex and face arrays they were built from: an
#: evaluation casts rays at, and measures distances to, the same mesh in several phases.
_RECENT_SCENES: deque[tuple[NDArray[np.floating], NDArray[np.integer],
                            o3d.t.geometry.RaycastingScene]] = deque(maxlen=3)


def raycasting_scene(mesh: TriangleMesh) -> o3d.t.geometry.RaycastingScene:
    """An Open3D ray-casting scene holding `mesh` (float32 vertices). A mesh whose vertex and
    face arrays are the very arrays of one of the last three scenes gets that scene back
    (its BVH costs about 0.5 s per million faces to build); meshes are never modified in
    place (TriangleMesh is frozen, and changed meshes are new arrays)."""
    for vertices, faces, scene in _RECENT_SCENES:
        if vertices is mesh.vertices and faces is mesh.faces:
            return scene
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.ascontiguousarray(mesh.vertices, np.float32)),  # type: ignore[call-overload]
                        o3d.core.Tensor(np.ascontiguousarray(mesh.faces, np.uint32)))  # type: ignore[call-overload]
    _RECENT_SCENES.append((mesh.vertices, mesh.faces, scene))
    return scene


def view_rays(poses: NDArray[np.float64], intr: Intrinsics, stride: int = 1
              ) -> NDArray[np.float32]:
    """Origin and direction (z = 1 in the camera) of every pixel's ray, row-major (of every
    block's centre ray with `stride` > 1, see `camera_directions`).

    Shape: poses (B, 4, 4) c2w -> (B, H * W, 6) float32.
    """
    dirs = camera_directions(intr, stride)
    rays = np.empty((len(poses), len(dirs), 6), dtype=np.float32)
    rays[:, :, :3] = poses[:, None, :3, 3]
    rays[:, :, 3:] = dirs @ np.transpose(poses[:, :3, :3], (0, 2, 1)).astype(np.float32)
    return rays


def ray_depth(scene: o3d.t.geometry.RaycastingScene, rays: NDArray[np.float32]
              ) -> NDArray[np.float32]:
    """First-hit t of each ray (depth for z = 1 directions), 0 where nothing is hit.

    Shape: rays (..., 6) -> (...).
    """
    flat = np.ascontiguousarray(rays.reshape(-1, 6), dtype=np.float32)
    t_hit = scene.cast_rays(o3d.core.Tensor.from_numpy(flat))["t_hit"].numpy()  # no copy
    t_hit[~np.isfinite(t_hit)] = 0.0
    return t_hit.reshape(rays.shape[:-1])


def cast_depth(scene: o3d.t.geometry.RaycastingScene, poses: NDArray[np.float64],
               intr: Intrinsics) -> NDArray[np.float32]:
    """Depth images of `scene` seen from `poses`, all views in one cast.

    Shape: poses (B, 4, 4) c2w -> (B, H, W) float32, 0 where a ray hits nothing.
    """
    return ray_depth(scene, view_rays(poses, intr)).reshape(len(poses), intr.height,
                                                             intr.width)


def render_depth(mesh: TriangleMesh, poses: NDArray[np.float64], intr: Intrinsics,
                 batch: int = 4) -> Iterator[NDArray[np.float32]]:
    """Depth images of `mesh` per camera, `batch` views per cast. Yields (H, W) float32."""
    scene = raycasting_scene(mesh)
    for start in range(0, len(poses), batch):
        yield from cast_depth(scene, np.asarray(poses[start:start + batch]), intr)


def to_camera(points: NDArray[np.float64], c2w: NDArray[np.float64]
              ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Camera-frame coordinates of world points. Shape: points (N, 3) -> x, y, z (N,)."""
    rot = c2w[:3, :3]
    d = [points[:, i] - c2w[i, 3] for i in range(3)]
    # R^T (p - t), written per column: numpy's (N, 3) @ (3, 3) is far slower for large N
    x, y, z = (d[0] * rot[0, k] + d[1] * rot[1, k] + d[2] * rot[2, k] for k in range(3))
    return x, y, z


def project(points: NDArray[np.float64], c2w: NDArray[np.float64], intr: Intrinsics
            ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Pixel coordinates and depth of world points in one camera.

    Shape: points (N, 3), c2w (4, 4) -> u (N,), v (N,), z (N,).
    """
    x, y, z = to_camera(points, c2w)
    safe = np.where(np.abs(z) > 1e-12, z, 1e-12)
    u = intr.fx * x / safe + intr.cx
    v = intr.fy * y / safe + intr.cy
    return u, v, z


def depth_at_pixels(scene: o3d.t.geometry.RaycastingScene, c2w: NDArray[np.float64],
                    intr: Intrinsics, keys: NDArray[np.int64], offset: float = 0.0
                    ) -> NDArray[np.float32]:
    """The mesh's depth along the rays through image points (col + offset, row + offset) of
    the pixels `keys` (row-major indices row * W + col): one ray per distinct pixel, or, with
    no offset and more keys than an eighth of the pixels, the whole depth image.

    Shape: keys (K,) -> (K,) float32, 0 where nothing is hit.
    """
    n_pix = intr.height * intr.width
    if offset == 0.0 and 8 * len(keys) >= n_pix:  # many: the whole image costs less
        return cast_depth(scene, c2w[None], intr).reshape(-1)[keys]
    idx, inverse = np.unique(keys, return_inverse=True)
    u = (idx % intr.width).astype(np.float64) + offset
    v = (idx // intr.width).astype(np.float64) + offset
    dirs = directions(intr, u, v) @ c2w[:3, :3].T
    depth = ray_depth(scene, np.concatenate([np.broadcast_to(c2w[:3, 3], dirs.shape), dirs],
                                            axis=1).astype(np.float32))
    return depth[inverse.reshape(-1)]
