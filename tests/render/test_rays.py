"""Ray bundles from pixels and pixel sampling."""

from __future__ import annotations

import pytest
import torch

from slamcore.errors import ConfigError
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.lie import so3_exp
from slamcore.geometry.rays import backproject
from slamcore.render.rays import RayBundle, pixel_grid, rays_from_pixels, sample_pixels
from slamcore.utils.runtime import make_generator
from tests.present import present

INTR = Intrinsics(width=16, height=12, fx=20.0, fy=22.0, cx=7.3, cy=5.6)


def _pose() -> torch.Tensor:
    c2w = torch.eye(4, dtype=torch.float64)
    c2w[:3, :3] = so3_exp(torch.tensor([0.1, -0.3, 0.2], dtype=torch.float64))
    c2w[:3, 3] = torch.tensor([0.5, -1.0, 2.0], dtype=torch.float64)
    return c2w


def test_rays_reach_the_backprojected_points_at_t_equal_depth() -> None:
    gen = torch.Generator().manual_seed(0)
    depth = torch.rand(INTR.height, INTR.width, generator=gen, dtype=torch.float64) + 0.5
    rgb = torch.rand(INTR.height, INTR.width, 3, generator=gen, dtype=torch.float64)
    c2w = _pose()
    u, v = pixel_grid(INTR.height, INTR.width)
    rays = rays_from_pixels(INTR, c2w, u, v, rgb=rgb, depth=depth)
    points = rays.origins + rays.dirs * present(rays.target_depth)[:, None]
    torch.testing.assert_close(points, backproject(INTR, depth, c2w))
    torch.testing.assert_close(rays.origins, c2w[:3, 3].expand(len(rays), 3))
    torch.testing.assert_close(rays.target_rgb, rgb.reshape(-1, 3))
    # z-normalised in the camera: the component along the optical axis is 1
    torch.testing.assert_close(rays.dirs @ c2w[:3, 2], torch.ones(len(rays), dtype=torch.float64))


def test_per_ray_poses_and_gradient_to_the_pose() -> None:
    c2w = _pose().requires_grad_(True)
    u, v = torch.tensor([0, 5, 15]), torch.tensor([0, 7, 11])
    rays = rays_from_pixels(INTR, c2w, u, v)
    (rays.origins.sum() + rays.dirs.sum()).backward()
    assert c2w.grad is not None and c2w.grad.abs().sum() > 0
    batch = rays_from_pixels(INTR, _pose().expand(3, 4, 4), u, v)
    torch.testing.assert_close(batch.dirs, rays.dirs.detach())
    torch.testing.assert_close(batch.origins, rays.origins.detach())


def test_sample_pixels_stays_off_the_border_is_distinct_and_seeded() -> None:
    u, v = sample_pixels(100, 80, 500, 20, make_generator(3))
    assert u.shape == v.shape == (500,)
    assert u.min() >= 20 and u.max() < 60 and v.min() >= 20 and v.max() < 80
    assert len(set(zip(u.tolist(), v.tolist()))) == 500
    u2, v2 = sample_pixels(100, 80, 500, 20, make_generator(3))
    assert torch.equal(u, u2) and torch.equal(v, v2)
    u3, _ = sample_pixels(100, 80, 500, 20, make_generator(4))
    assert not torch.equal(u, u3)
    # all of a tiny window: every inner pixel exactly once
    u, v = sample_pixels(5, 4, 6, 1, make_generator(0))  # 3 x 2 inner pixels
    assert sorted(zip(v.tolist(), u.tolist())) == [(r, c) for r in range(1, 4) for c in range(1, 3)]


def test_sample_pixels_rejects_impossible_requests() -> None:
    with pytest.raises(ConfigError, match="1024 pixels"):
        sample_pixels(40, 40, 1024, 10, make_generator(0))
    with pytest.raises(ConfigError):
        sample_pixels(30, 30, 1, 15, make_generator(0))


def test_bundle_select_cat_and_shape_checks() -> None:
    rays = RayBundle(torch.zeros(4, 3), torch.ones(4, 3), torch.rand(4, 3), torch.arange(4.0))
    both = RayBundle.cat([rays.select(slice(0, 1)), rays.select(torch.tensor([2, 3]))])
    assert len(both) == 3 and present(both.target_depth).tolist() == [0.0, 2.0, 3.0]
    assert RayBundle.cat([rays, RayBundle(torch.zeros(1, 3), torch.ones(1, 3))]).target_rgb is None
    with pytest.raises(ValueError):
        RayBundle(torch.zeros(4, 3), torch.ones(3, 3))
    with pytest.raises(ValueError):
        RayBundle(torch.zeros(4, 3), torch.ones(4, 3), target_depth=torch.zeros(4, 1))
