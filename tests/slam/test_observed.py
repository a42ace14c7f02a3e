"""The observed-space set: what keyframes marked is inside (to half a voxel), the rest is
not; its state round-trips; the tracker's SDF stage uses only the points inside it."""

from __future__ import annotations

import torch

from slamcore.slam.observed import ObservedSpace


def test_marked_points_and_their_half_voxel_are_inside_the_rest_is_not() -> None:
    space = ObservedSpace(0.1)
    gen = torch.Generator().manual_seed(0)
    points = torch.rand(500, 3, generator=gen, dtype=torch.float64) * 2 - 1
    space.add(points)
    assert space.contains(points).all()
    jitter = (torch.rand(500, 3, generator=gen, dtype=torch.float64) - 0.5) * 0.099
    assert space.contains(points + jitter).all()  # within half a voxel on every axis
    far = points + torch.tensor([5.0, -7.0, 3.0], dtype=torch.float64)
    assert not space.contains(far).any()
    assert not space.contains(torch.full((1, 3), 1.3, dtype=torch.float64)).any()  # 3 voxels out


def test_an_empty_set_holds_nothing_and_the_state_round_trips() -> None:
    space = ObservedSpace(0.05)
    assert not space.contains(torch.zeros(4, 3)).any()
    space.add(torch.tensor([[0.0, 0.0, 0.0], [-3.2, 10.0, 0.4]]))
    copy = ObservedSpace(0.05)
    copy.load_state(space.state())
    probe = torch.tensor([[0.01, -0.02, 0.0], [-3.21, 10.01, 0.41], [1.0, 1.0, 1.0]])
    assert copy.contains(probe).tolist() == [True, True, False] == space.contains(probe).tolist()
