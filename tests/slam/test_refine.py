"""The final refinement (mapping.final_iterations): more fitting on the keyframes' rays."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest
import torch

from slamcore.config import preset
from slamcore.slam.frames import FrameTensors
from slamcore.slam.keyframes import KeyframeRays, KeyframeStore
from slamcore.slam.mapper import cosine_decay
from slamcore.slam.system import SlamSystem
from tests.slam.fitted import gt_pose, tiny_system


def _keyframe_depth_loss(system: SlamSystem) -> float:
    """Unweighted depth loss on every stored keyframe ray, without jitter (deterministic)."""
    rays = system.keyframes.all_rays()
    poses = system.keyframes.poses[rays.keyframe]
    with torch.no_grad():
        terms = system.mapper.objective(system.field, poses, rays.dirs, rays.rgb, rays.depth,
                                        None)
    return float(terms.depth)


@pytest.mark.slow
def test_refinement_lowers_the_keyframe_loss_and_keeps_known_poses(tiny_sequence: Path) -> None:
    torch.manual_seed(0)
    cfg = preset("tiny")
    cfg = dataclasses.replace(cfg, mapping=dataclasses.replace(cfg.mapping, final_iterations=60))
    system, seq = tiny_system(cfg, tiny_sequence)
    for i in range(len(seq)):
        system.process(FrameTensors.from_frame(seq.frame(i), torch.device("cpu")),
                       gt_pose(seq, i))
    poses = system.keyframes.poses.clone()
    before = _keyframe_depth_loss(system)
    steps: list[int] = []
    loss = system.refine(lambda done, _: steps.append(done))
    after = _keyframe_depth_loss(system)
    assert steps == list(range(1, 61)) and torch.isfinite(torch.tensor(loss))
    assert after < 0.8 * before, (before, after)
    assert torch.equal(system.keyframes.poses, poses)  # MAP mode: known poses stay
    # the decayed learning rate is restored afterwards (the saved optimiser state is unchanged)
    assert [g["lr"] for g in system.mapper.optimizer.param_groups] == [cfg.mapping.lr] * 2


def test_cosine_decay_runs_from_one_to_the_end_factor() -> None:
    assert cosine_decay(0, 100, 0.05) == 1.0
    assert cosine_decay(100, 100, 0.05) == pytest.approx(0.05)
    assert cosine_decay(50, 100, 0.05) == pytest.approx(0.525)
    values = [cosine_decay(i, 100, 0.05) for i in range(101)]
    assert all(a >= b for a, b in zip(values, values[1:]))


def _mapped(tiny_sequence: Path, **mapping: Any) -> SlamSystem:
    """The tiny preset with these mapping settings, every frame of the sequence mapped at its
    ground-truth pose."""
    cfg = preset("tiny")
    cfg = dataclasses.replace(cfg, mapping=dataclasses.replace(cfg.mapping, **mapping))
    system, seq = tiny_system(cfg, tiny_sequence)
    for i in range(len(seq)):
        system.process(FrameTensors.from_frame(seq.frame(i), torch.device("cpu")),
                       gt_pose(seq, i))
    return system


@pytest.mark.slow
@pytest.mark.parametrize("every", [0, 1])
def test_the_refinement_steps_the_poses_at_its_own_interval_on_a_falling_rate(
        tiny_sequence: Path, every: int) -> None:
    """mapping.final_pose_update_every = 0 keeps pose_update_every (5 here), so 3 iterations
    make no pose step; 1 steps every keyframe pose but the first after each iteration. The
    pose learning rates end at pose_lr * final_pose_lr_end."""
    system = _mapped(tiny_sequence, pose_update_every=5, final_pose_update_every=every,
                     final_pose_lr_end=0.1, pose_lr_rot=1e-2, pose_lr_trans=2e-2)
    start = system.keyframes.poses.clone()
    refinement = system.mapper.refinement(system.keyframes, 3, optimise_poses=True)
    moved = (refinement.run().keyframe_poses - start).abs().amax(dim=(1, 2))
    assert len(moved) >= 3 and float(moved[0]) == 0.0  # the first keyframe holds the gauge
    if every == 0:
        assert float(moved.max()) < 1e-6
    else:
        assert float(moved[1:].min()) > 1e-4
    rates = [group["lr"] for group in refinement.poses.optimizer.param_groups]
    assert rates == pytest.approx([1e-3, 2e-3])


@pytest.mark.slow
@pytest.mark.parametrize("final_n_rays", [0, 40])
def test_the_refinement_draws_final_n_rays_rays_an_iteration(
        tiny_sequence: Path, monkeypatch: pytest.MonkeyPatch, final_n_rays: int) -> None:
    """mapping.final_n_rays sets the refinement's batch; 0 keeps mapping.n_rays (256 here),
    which the mapping steps of the frame loop use either way."""
    system = _mapped(tiny_sequence, final_n_rays=final_n_rays)
    drawn: list[int] = []
    sample = KeyframeStore.sample

    def spy(store: KeyframeStore, n: int, generator: torch.Generator) -> KeyframeRays:
        drawn.append(n)
        return sample(store, n, generator)

    monkeypatch.setattr(KeyframeStore, "sample", spy)
    system.mapper.refinement(system.keyframes, 3, optimise_poses=True).run()
    assert drawn == [final_n_rays or 256] * 3
    assert system.cfg.mapping.n_rays == 256
