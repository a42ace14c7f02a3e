"""The loss terms: zero at their targets, hand-computed values, count balancing."""

from __future__ import annotations

import pytest
import torch

from slamcore.config.sections import LossConfig
from slamcore.losses import (
    band_masks,
    compute_losses,
    depth_loss,
    rgb_loss,
    sdf_losses,
    smoothness_loss,
    smoothness_patch,
    valid_depth,
)
from slamcore.render.rays import RayBundle
from slamcore.render.renderer import RenderOutput
from slamcore.utils.runtime import make_generator
from tests.present import present

TR = 0.1
D = torch.float64


def _case() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Two rays: one with depth 1 and samples in front / in the band / behind; one invalid."""
    t = torch.tensor([[0.5, 0.95, 1.0, 1.2], [0.5, 0.95, 1.0, 1.2]], dtype=D)
    sdf = torch.tensor([[0.05, 0.02, 0.0, -0.2], [0.3, 0.1, 0.0, 0.0]], dtype=D)
    depth = torch.tensor([1.0, 0.0], dtype=D)
    return t, sdf, depth


def test_rgb_loss_hand_value_with_missing_depth_weight() -> None:
    pred = torch.tensor([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    target = torch.zeros(2, 3)
    valid = torch.tensor([True, False])
    # (0 + 3 * (0.5 * 1)^2) / 6
    assert rgb_loss(pred, target, valid, 0.5).item() == pytest.approx(0.125)
    assert rgb_loss(pred, target, None).item() == pytest.approx(0.5)
    assert rgb_loss(target, target, valid, 0.5).item() == 0.0


def test_depth_loss_only_on_valid_depth() -> None:
    pred = torch.tensor([1.0, 2.0, 3.0])
    target = torch.tensor([1.5, 0.0, 2.0])
    valid = valid_depth(target)
    assert valid.tolist() == [True, False, True]
    assert depth_loss(pred, target, valid).item() == pytest.approx((0.25 + 1.0) / 2)
    assert depth_loss(target, target, valid).item() == 0.0
    assert depth_loss(pred, target, torch.zeros(3, dtype=torch.bool)).item() == 0.0
    assert valid_depth(torch.tensor([1.0, 5.0, 6.0]), 5.0).tolist() == [True, False, False]


def test_band_masks_and_count_balancing_by_hand() -> None:
    t, _, depth = _case()
    m = band_masks(t, depth, TR, valid_depth(depth))
    assert m.front.tolist() == [[True, False, False, False], [False] * 4]
    assert m.band.tolist() == [[False, True, True, False], [False] * 4]
    # 1 free-space and 2 band samples: weights 1 - 1/3 and 1 - 2/3
    assert m.fs_weight.item() == pytest.approx(2 / 3)
    assert m.sdf_weight.item() == pytest.approx(1 / 3)


def test_sdf_and_free_space_losses_by_hand() -> None:
    t, sdf, depth = _case()
    band, fs = sdf_losses(t, sdf, depth, TR, valid_depth(depth))
    # band: (0.95 + 0.02 - 1)^2 + (1.0 + 0 - 1)^2 over 8 samples, x 1/3
    assert band.item() == pytest.approx(0.03**2 / 8 / 3)
    # free space: (0.05 / 0.1 - 1)^2 over 8 samples, x 2/3
    assert fs.item() == pytest.approx(0.25 / 8 * 2 / 3)


def test_sdf_losses_are_zero_at_their_targets() -> None:
    t = torch.linspace(0.0, 3.0, 61, dtype=D).expand(3, 61)
    depth = torch.tensor([1.0, 2.0, 0.0], dtype=D)
    d = depth[:, None]
    target_sdf = torch.where(t < d - TR, TR, d - t)  # tr in front, exact inside the band
    target_sdf = torch.where(t > d + TR, -5.0, target_sdf)  # behind: unsupervised
    band, fs = sdf_losses(t, target_sdf, depth, TR, valid_depth(depth))
    assert band.item() == pytest.approx(0.0, abs=1e-20) and fs.item() == pytest.approx(0.0, abs=1e-20)


def test_no_valid_depth_gives_zero_not_nan() -> None:
    t = torch.rand(4, 5)
    depth = torch.zeros(4)
    band, fs = sdf_losses(t, torch.rand(4, 5), depth, TR, valid_depth(depth))
    assert band.item() == 0.0 and fs.item() == 0.0


def _output(t: torch.Tensor, sdf: torch.Tensor, rgb: torch.Tensor, depth: torch.Tensor) -> RenderOutput:
    zeros = torch.zeros_like(depth)
    return RenderOutput(rgb=rgb, depth=depth, depth_var=zeros, acc=zeros,
                        weights=torch.zeros_like(t), t=t, sdf=sdf)


def test_compute_losses_weights_the_terms() -> None:
    t, sdf, depth = _case()
    rgb_pred = torch.tensor([[0.5, 0.5, 0.5], [0.0, 0.0, 0.0]], dtype=D)
    rays = RayBundle(torch.zeros(2, 3, dtype=D), torch.ones(2, 3, dtype=D),
                     target_rgb=torch.zeros(2, 3, dtype=D), target_depth=depth)
    out = _output(t, sdf, rgb_pred, torch.tensor([1.2, 3.0], dtype=D))
    cfg = LossConfig(rgb=5.0, depth=0.1, sdf=1000.0, free_space=10.0, smooth=1e-6, rgb_missing=0.5)
    terms = compute_losses(out, rays, cfg, TR)
    assert terms.rgb.item() == pytest.approx(3 * 0.25 / 6)
    assert terms.depth.item() == pytest.approx(0.04)  # only the valid ray: (1.2 - 1)^2
    assert terms.sdf.item() == pytest.approx(0.03**2 / 24)
    assert terms.free_space.item() == pytest.approx(0.25 / 12)
    expected = 5 * terms.rgb + 0.1 * terms.depth + 1000 * terms.sdf + 10 * terms.free_space
    assert terms.total.item() == pytest.approx(expected.item())
    # a bundle without targets: every supervised term is zero
    bare = compute_losses(out, RayBundle(rays.origins, rays.dirs), cfg, TR)
    assert bare.total.item() == 0.0


def test_losses_backpropagate_to_the_sdf() -> None:
    t, sdf, depth = _case()
    sdf = sdf.clone().requires_grad_(True)
    rays = RayBundle(torch.zeros(2, 3, dtype=D), torch.ones(2, 3, dtype=D), target_depth=depth)
    out = _output(t, sdf, torch.zeros(2, 3, dtype=D), torch.ones(2, dtype=D))
    compute_losses(out, rays, LossConfig(), TR).total.backward()
    # d/ds of 1000 * (1/3) * (t + s - d)^2 / 8 at the sample with error -0.03
    grad = present(sdf.grad)
    assert grad[0, 1].item() == pytest.approx(1000 / 3 / 8 * 2 * -0.03)
    # free space: 10 * (2/3) * (s/tr - 1)^2 / 8 -> derivative 10 * 2/3 / 8 * 2 * (-0.5) / tr
    assert grad[0, 0].item() == pytest.approx(10 * 2 / 3 / 8 * 2 * -0.5 / TR)
    assert grad[0, 3].item() == 0.0 and torch.all(grad[1] == 0)


def test_smoothness_loss_by_hand() -> None:
    p = 4
    x = torch.arange(p, dtype=D)[:, None, None, None].expand(p, p, p, 2)
    # only x varies, by 0.5 per step, in 2 channels: (p-1) p^2 * 2 * 0.25 / p^3
    assert smoothness_loss(0.5 * x).item() == pytest.approx((p - 1) * p * p * 2 * 0.25 / p**3)
    assert smoothness_loss(torch.ones(p, p, p, 3)).item() == 0.0
    z = torch.arange(p, dtype=D)[None, None, :, None].expand(p, p, p, 1)
    assert smoothness_loss(z).item() == pytest.approx((p - 1) * p * p / p**3)


def test_smoothness_patch_lies_inside_the_bounds_on_a_voxel_grid() -> None:
    bounds = torch.tensor([[-2.0, -1.0, 0.0], [2.0, 3.0, 5.0]], dtype=D)
    pts = smoothness_patch(bounds, 32, 0.1, 0.05, make_generator(0))
    assert pts.shape == (32, 32, 32, 3) and pts.dtype == D
    assert torch.all(pts >= bounds[0] + 0.05) and torch.all(pts <= bounds[1] - 0.05)
    torch.testing.assert_close(pts[1:, :, :, 0] - pts[:-1, :, :, 0],
                               torch.full((31, 32, 32), 0.1, dtype=D))
    again = smoothness_patch(bounds, 32, 0.1, 0.05, make_generator(0))
    other = smoothness_patch(bounds, 32, 0.1, 0.05, make_generator(1))
    assert torch.equal(pts, again) and not torch.equal(pts, other)
    # an axis too short for 32 x 0.1 m: the spacing shrinks to fit
    thin = torch.tensor([[0.0, 0.0, 0.0], [4.0, 4.0, 1.0]], dtype=D)
    pts = smoothness_patch(thin, 32, 0.1, 0.05, make_generator(0))
    assert torch.all(pts >= thin[0] + 0.05) and torch.all(pts <= thin[1] - 0.05)
    assert (pts[0, 0, 1, 2] - pts[0, 0, 0, 2]).item() == pytest.approx(0.9 / 32)


def test_config_defaults_are_coslam_replica() -> None:
    cfg = LossConfig()
    assert (cfg.rgb, cfg.depth, cfg.sdf, cfg.free_space, cfg.smooth) == (5.0, 0.1, 1000.0, 10.0, 1e-6)
