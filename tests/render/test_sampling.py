"""Depth samples along rays: counts, order, ranges, jitter and determinism."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from slamcore.config.sections import RenderConfig
from slamcore.errors import ConfigError
from slamcore.render.rays import RayBundle
from slamcore.render.sampling import sample_depths
from slamcore.utils.runtime import make_generator

CFG = RenderConfig(n_uniform=32, n_surface=11, surface_range=0.1, near=0.0, far=5.0)


def _rays(depth: list[float] | None, dtype: torch.dtype = torch.float32) -> RayBundle:
    n = 4 if depth is None else len(depth)
    target = None if depth is None else torch.tensor(depth, dtype=dtype)
    return RayBundle(torch.zeros(n, 3, dtype=dtype), torch.ones(n, 3, dtype=dtype),
                     target_depth=target)


def test_shapes_order_and_ranges_with_jitter() -> None:
    rays = _rays([1.0, 2.5, 0.0, 4.95, 0.05])
    t = sample_depths(rays, CFG, make_generator(0))
    assert t.shape == (5, 43) and t.dtype == torch.float32
    assert torch.all(t[:, 1:] >= t[:, :-1])
    assert t.min() >= CFG.near and t[[0, 1, 2, 4]].max() <= CFG.far
    for row, d in ((0, 1.0), (1, 2.5), (3, 4.95)):
        near_surface = ((t[row] - d).abs() <= CFG.surface_range + 1e-6).sum()
        assert near_surface >= CFG.n_surface  # the 11 guided samples (+ uniform ones nearby)
    # invalid depth: 43 samples spread over [near, far], one per stratum of each set
    counts = torch.histc(t[2], bins=11, min=0.0, max=5.0)
    assert counts.min() >= 3
    # a depth near `near`: samples clamped at near, never negative
    assert (t[4] == 0.0).sum() >= 1


def test_stratification_one_sample_per_bin() -> None:
    cfg = dataclasses.replace(CFG, n_surface=0)
    t = sample_depths(_rays(None), cfg, make_generator(1))
    bins = torch.floor(t / (5.0 / 32)).long()
    assert torch.equal(bins, torch.arange(32).expand(4, 32))


def test_no_jitter_gives_bin_centres_and_a_sample_on_the_depth() -> None:
    rays = _rays([2.0], torch.float64)
    a = sample_depths(rays, CFG, None)
    b = sample_depths(rays, dataclasses.replace(CFG, jitter=False), make_generator(0))
    assert torch.equal(a, b)
    assert torch.any(a[0] == 2.0)  # odd n_surface: the centre sample is the measured depth
    assert torch.any((a[0] - 5.0 / 64).abs() < 1e-12)  # first uniform bin centre


def test_seeded_generator_is_deterministic() -> None:
    rays = _rays([1.0, 3.0])
    a = sample_depths(rays, CFG, make_generator(7))
    b = sample_depths(rays, CFG, make_generator(7))
    c = sample_depths(rays, CFG, make_generator(8))
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_no_targets_and_bad_budgets() -> None:
    t = sample_depths(_rays(None), CFG, make_generator(0))
    assert t.shape == (4, 43) and t.min() >= 0 and t.max() <= 5
    with pytest.raises(ConfigError, match="render.n_uniform"):
        sample_depths(_rays(None), dataclasses.replace(CFG, n_uniform=0, n_surface=0))
    with pytest.raises(ConfigError, match="render.far"):
        sample_depths(_rays(None), dataclasses.replace(CFG, far=0.0))
