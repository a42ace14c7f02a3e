"""render_rays and render_image on analytic fields: exact depth, first surface, gradients."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from slamcore.config.sections import RenderConfig
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.lie import apply_update, so3_exp
from slamcore.render.rays import pixel_grid, rays_from_pixels
from slamcore.render.renderer import render_image, render_rays
from slamcore.utils.runtime import make_generator
from tests.present import present
from tests.render.analytic_fields import PlaneField, SphereField, TwoWallsField, sphere_depth

INTR = Intrinsics(width=12, height=10, fx=10.0, fy=10.0, cx=5.5, cy=4.5)
CFG = RenderConfig()
TR = 0.1


def _rays(depth: torch.Tensor | None, c2w: torch.Tensor | None = None):
    c2w = torch.eye(4, dtype=torch.float64) if c2w is None else c2w
    u, v = pixel_grid(INTR.height, INTR.width)
    return rays_from_pixels(INTR, c2w, u, v, depth=depth)


def test_plane_renders_its_exact_depth_with_guided_samples() -> None:
    field = PlaneField(2.0)
    depth = torch.full((INTR.height, INTR.width), 2.0, dtype=torch.float64)
    exact = dataclasses.replace(CFG, n_uniform=0)  # symmetric samples around the surface
    out = render_rays(field, _rays(depth), exact, TR)
    assert field.calls == 1  # one query for all R*S points
    torch.testing.assert_close(out.depth, depth.reshape(-1), atol=1e-7, rtol=0)  # the +1e-8
    torch.testing.assert_close(out.rgb, torch.tensor([0.2, 0.4, 0.6], dtype=torch.float64)
                               .expand(120, 3))
    torch.testing.assert_close(out.acc, torch.ones(120, dtype=torch.float64))
    # the default budget: uniform samples near the surface bias it by well under a millimetre
    out = render_rays(field, _rays(depth), CFG, TR)
    assert out.t.shape == out.sdf.shape == out.weights.shape == (120, 43)
    assert (out.depth - 2.0).abs().max() < 1e-3
    torch.testing.assert_close(out.sdf, 2.0 - out.t)  # sdf in metres along z-normalised rays


def test_jittered_plane_depth_within_half_the_surface_spacing() -> None:
    depth = torch.full((INTR.height, INTR.width), 1.3, dtype=torch.float64)
    out = render_rays(PlaneField(1.3), _rays(depth), CFG, TR, make_generator(0))
    spacing = 2 * CFG.surface_range / CFG.n_surface
    assert (out.depth - 1.3).abs().max() < spacing / 2


def test_sphere_depth_matches_the_ray_intersection() -> None:
    field = SphereField((0.1, -0.05, 2.0), 0.9)
    c2w = torch.eye(4, dtype=torch.float64)
    c2w[:3, :3] = so3_exp(torch.tensor([0.02, -0.03, 0.01], dtype=torch.float64))
    rays = _rays(None, c2w)
    t_hit = sphere_depth(field, rays.origins, rays.dirs)
    hit = t_hit > 0
    normal = (rays.origins + rays.dirs * t_hit[:, None]
              - torch.tensor(field.center, dtype=torch.float64)) / field.radius
    facing = -(normal * rays.dirs).sum(1) / rays.dirs.norm(dim=1) > 0.7  # incidence < 45 deg
    guided = dataclasses.replace(rays, target_depth=t_hit)
    cfg = dataclasses.replace(CFG, n_surface=41, surface_range=0.1)
    out = render_rays(field, guided, cfg, TR)
    assert hit.sum() > 40 and (hit & facing).sum() > 20
    err = (out.depth - t_hit).abs()
    assert err[hit & facing].max() < 2e-3
    assert err[hit].max() < 1e-2  # grazing rays widen the bell (SDF is not ray distance)


def test_first_surface_mask_hides_the_wall_behind() -> None:
    field = TwoWallsField(z1=1.0, z2=1.6, width=0.2)
    cfg = RenderConfig(n_uniform=200, n_surface=0, far=3.0, jitter=False)
    out = render_rays(field, _rays(None), cfg, TR)
    assert (out.depth - 1.0).abs().max() < 3.0 / 200
    assert out.rgb[:, 0].min() > 0.999 and out.rgb[:, 2].max() < 1e-3  # red front wall only
    # without the mask the blue wall would contribute: check the field really has it
    behind = out.t > 1.5
    assert (out.sdf[behind] < 0).any() and (out.weights[behind] == 0).all()


def test_gradient_flows_to_the_pose() -> None:
    field = PlaneField(2.0)
    pose = torch.eye(4, dtype=torch.float64)
    depth = torch.full((INTR.height, INTR.width), 2.0, dtype=torch.float64)
    cfg = dataclasses.replace(CFG, n_surface=41)
    u, v = pixel_grid(INTR.height, INTR.width)

    def mean_depth(tau: torch.Tensor) -> torch.Tensor:
        c2w = apply_update(pose, torch.zeros(3, dtype=torch.float64), tau)
        return render_rays(field, rays_from_pixels(INTR, c2w, u, v, depth=depth), cfg, TR).depth.mean()

    tau = torch.tensor([0.0, 0.0, 0.004], dtype=torch.float64, requires_grad=True)
    mean_depth(tau).backward()
    eps = 1e-6
    e = torch.tensor([0.0, 0.0, eps], dtype=torch.float64)
    fd = (mean_depth(tau.detach() + e) - mean_depth(tau.detach() - e)) / (2 * eps)
    assert present(tau.grad)[2].item() == pytest.approx(fd.item(), rel=1e-5)
    assert present(tau.grad)[2].item() == pytest.approx(-1.0, abs=0.05)  # moving forward shortens depth


def test_render_image_matches_render_rays_and_chunking() -> None:
    field = SphereField((0.0, 0.0, 2.0), 0.8)
    c2w = torch.eye(4, dtype=torch.float64)
    a = render_image(field, INTR, c2w, CFG, TR, chunk=7)
    b = render_image(field, INTR, c2w, CFG, TR, chunk=1000)
    assert a.depth.shape == (10, 12) and a.rgb.shape == (10, 12, 3)
    torch.testing.assert_close(a.depth, b.depth)
    torch.testing.assert_close(a.rgb, b.rgb)
    rays = _rays(None, c2w)
    t_hit = sphere_depth(field, rays.origins, rays.dirs).reshape(10, 12)
    hit = t_hit > 0
    assert hit.sum() > 40
    # unguided samples: within the uniform sample spacing
    assert (a.depth - t_hit)[hit].abs().max() < 5.0 / 43
    g = render_image(field, INTR, c2w, CFG, TR, guide_depth=t_hit)
    assert (g.depth - t_hit)[hit].abs().max() < 1e-2
    assert (g.depth - t_hit)[hit].abs().median() < 2e-3
    guide = t_hit
    with pytest.raises(ValueError, match="guide depth"):
        render_image(field, INTR, c2w, CFG, TR, guide_depth=guide[:5])


def test_render_image_with_a_stride_is_the_full_image_subsampled() -> None:
    field = SphereField((0.0, 0.0, 2.0), 0.8)
    c2w = torch.eye(4, dtype=torch.float64)
    full = render_image(field, INTR, c2w, CFG, TR)
    rays = _rays(None, c2w)
    guide = sphere_depth(field, rays.origins, rays.dirs).reshape(10, 12)
    every3 = render_image(field, INTR, c2w, CFG, TR, stride=3)
    assert every3.depth.shape == (4, 4)  # rows 0, 3, 6, 9; columns 0, 3, 6, 9
    torch.testing.assert_close(every3.depth, full.depth[::3, ::3])
    guided = render_image(field, INTR, c2w, CFG, TR, guide_depth=guide, stride=3)
    whole = render_image(field, INTR, c2w, CFG, TR, guide_depth=guide)
    torch.testing.assert_close(guided.depth, whole.depth[::3, ::3])
