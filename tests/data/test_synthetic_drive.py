"""The vehicle's drive: rigid poses, vehicle height, smooth motion, forward view, clearance,
over a whole loop of every scene (no rendering)."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import open3d.core as o3c
import pytest

from slamcore.data.synthetic.scenes import SCENES
from slamcore.data.synthetic.sequence import World, build_world
from slamcore.data.synthetic.trajectory import FPS, camera_rotations, loop_path, trajectory
from slamcore.geometry.quaternion import is_rigid, rotation_angle


def _drive(name: str, seed: int, n: int) -> tuple[np.ndarray, World]:
    world = build_world(name, seed)
    path = loop_path(world.spec.waypoints)
    return trajectory(path, n, world.spec.profile, np.random.default_rng(seed)), world


def test_camera_axes_convention() -> None:
    r = camera_rotations(np.array([0.0, np.pi / 2]), np.zeros(2), np.zeros(2))
    # heading +x: camera z (forward) = world +x, camera y (down) = world -z, x (right) = -y
    np.testing.assert_allclose(r[0], [[0, 0, 1], [-1, 0, 0], [0, -1, 0]], atol=1e-12)
    np.testing.assert_allclose(r[1][:, 2], [0, 1, 0], atol=1e-12)
    up = camera_rotations(np.zeros(1), np.array([0.1]), np.zeros(1))[0]
    assert up[2, 2] == pytest.approx(np.sin(0.1))  # positive pitch looks up


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SCENES))
def test_drive_is_smooth_rigid_and_clear_of_geometry(name: str) -> None:
    n = 1200  # 40 s: at least one full loop
    poses, world = _drive(name, 4, n)
    assert all(is_rigid(p, tol=1e-9) for p in poses[::50])
    pos = poses[:, :3, 3]
    assert np.all((pos[:, 2] > 0.4) & (pos[:, 2] < 1.0))
    vel = np.diff(pos, axis=0) * FPS
    speed = np.linalg.norm(vel, axis=1)
    assert speed.min() > 0.3 and speed.max() < 1.0 and 0.5 < speed.mean() < 1.0
    acc = np.linalg.norm(np.diff(vel, axis=0), axis=1) * FPS
    assert acc.max() < 1.0  # m/s^2
    rel = np.einsum("nji,njk->nik", poses[:-1, :3, :3], poses[1:, :3, :3])
    rate = rotation_angle(rel) * FPS
    assert rate.max() < 1.0  # rad/s
    assert np.abs(np.diff(rate)).max() * FPS < 3.0  # rad/s^2
    forward = poses[:-1, :3, 2]
    heading = vel / speed[:, None]
    assert np.einsum("nc,nc->n", forward, heading).min() > 0.97  # looks along the path
    assert poses[:, 2, 1].max() < -0.98  # camera y points (nearly) down
    length = np.linalg.norm(np.diff(pos[:, :2], axis=0), axis=1).sum()
    assert length > loop_path(world.spec.waypoints).length  # the whole loop was covered
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3c.Tensor(world.mesh.vertices.astype(np.float32)),
                        o3c.Tensor(world.mesh.faces.astype(np.uint32)))
    clearance = scene.compute_distance(o3c.Tensor(pos.astype(np.float32))).numpy()
    assert clearance.min() > 0.4, f"camera passes {clearance.min():.2f} m from a surface"


def test_drive_turns() -> None:
    poses, _ = _drive("warehouse", 0, 900)
    yaw = np.unwrap(np.arctan2(poses[:, 1, 2], poses[:, 0, 2]))
    assert abs(yaw[-1] - yaw[0]) > np.pi / 2
