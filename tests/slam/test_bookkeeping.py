"""Pose updates, constant velocity, pose graph and keyframe store (no field needed)."""

from __future__ import annotations

import numpy as np
import torch

from slamcore.geometry.quaternion import pose_from_tq
from slamcore.slam.keyframes import KeyframeStore
from slamcore.slam.pose import PoseUpdates, constant_velocity, relative_motion
from slamcore.slam.posegraph import PoseGraph


def _pose(t: list[float], yaw: float) -> torch.Tensor:
    q = np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])
    return torch.from_numpy(pose_from_tq(np.array(t), q))


def test_constant_velocity_extrapolates_a_screw_motion() -> None:
    p0, p1, p2 = _pose([0, 0, 0], 0.0), _pose([1, 0, 0], 0.1), None
    step = torch.linalg.inv(p0) @ p1
    p2 = p1 @ step
    assert torch.allclose(constant_velocity(p1, p0), p2, atol=1e-12)
    assert torch.allclose(constant_velocity(p1, None), p1)


def test_pose_updates_start_at_the_base_and_move_with_gradients() -> None:
    base = torch.stack([_pose([0, 0, 1], 0.2), _pose([1, 1, 0], -0.3)])
    params = PoseUpdates(base)
    assert torch.allclose(params(), base)
    target = torch.tensor([0.5, -0.2, 0.1], dtype=torch.float64)
    opt = params.optimizer(1e-2, 1e-2)
    for _ in range(300):
        loss = ((params()[:, :3, 3] - target) ** 2).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert torch.allclose(params()[:, :3, 3], target.expand(2, 3), atol=1e-3)
    trans, rot = relative_motion(base[0], base[0])
    assert trans == 0.0 and rot < 1e-6


def test_pose_graph_carries_keyframe_corrections_to_frames() -> None:
    kf = torch.stack([_pose([0, 0, 0], 0.0)])
    graph = PoseGraph()
    frame_pose = _pose([0.5, 0.1, 0.0], 0.05)
    graph.add(0, 0.0, kf[0], 0, kf[0])
    graph.add(1, 0.1, frame_pose, 0, kf[0])
    assert torch.allclose(graph.poses(kf)[1], frame_pose)
    moved = _pose([1.0, 0.0, 0.0], 0.3)[None]
    assert torch.allclose(graph.poses(moved)[1], moved[0] @ frame_pose)
    again = PoseGraph.from_state(graph.state(), torch.device("cpu"))
    assert torch.allclose(again.poses(moved), graph.poses(moved))
    assert again.timestamps == [0.0, 0.1]


def test_keyframe_store_samples_and_round_trips(tmp_path) -> None:  # type: ignore[no-untyped-def]
    store = KeyframeStore()
    for k in range(3):
        n = 10 + k
        store.add(5 * k, _pose([k, 0, 0], 0.0).float(), torch.randn(n, 3), torch.rand(n, 3),
                  torch.full((n,), float(k + 1)))
    gen = torch.Generator().manual_seed(0)
    batch = store.sample(64, gen)
    # each ray's depth identifies its keyframe: depth == keyframe id + 1
    assert torch.equal(batch.depth, batch.keyframe.float() + 1)
    again = KeyframeStore.from_state(store.state(), torch.device("cpu"))
    assert again.frame_ids == [0, 5, 10]
    assert torch.equal(again.all_rays().dirs, store.all_rays().dirs)
    path = store.save_npz(tmp_path / "keyframes.npz")
    with np.load(path) as data:
        assert data["poses"].shape == (3, 4, 4) and len(data["depth"]) == 33


def test_keyframe_store_growing_keeps_every_ray_in_order_and_saves_only_those() -> None:
    store, added = KeyframeStore(), []
    gen = torch.Generator().manual_seed(1)
    for k in range(9):  # sizes that make the buffers grow several times, and once not
        n = [5, 1, 40, 3, 3, 100, 7, 0, 64][k]
        rays = (torch.randn(n, 3, generator=gen), torch.rand(n, 3, generator=gen),
                torch.rand(n, generator=gen))
        store.add(k, torch.eye(4), *rays)
        added.append(rays)
    got = store.all_rays()
    for i, name in enumerate(("dirs", "rgb", "depth")):
        assert torch.equal(getattr(got, name), torch.cat([r[i] for r in added]))
    assert torch.equal(got.keyframe, torch.cat([torch.full((len(r[2]),), k)
                                                for k, r in enumerate(added)]))
    state = store.state()
    # a saved view would carry the whole (larger) buffer into the checkpoint
    assert state["dirs"].untyped_storage().nbytes() == 223 * 3 * 4
    again = KeyframeStore.from_state(state, torch.device("cpu"))
    assert torch.equal(again.all_rays().rgb, got.rgb) and again.frame_ids == list(range(9))
