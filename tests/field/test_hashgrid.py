"""Hash grid: layout, exact trilinear interpolation, hashing, gradcheck and backend parity."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest
import torch
from torch import nn

from slamcore.config.sections import Backend, EncodingConfig
from slamcore.errors import ConfigError
from slamcore.field.hashgrid import PRIMES, HashGrid, grid_layout, hashgrid_torch
from tests.field.conftest import available_backends

UNIT_BOUNDS = torch.tensor([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])


def _table(grid: HashGrid) -> nn.Parameter:
    """The grid's own table (None only with the tcnn backend, which these tests skip)."""
    assert grid.table is not None
    return grid.table


def _tensor(value: object) -> torch.Tensor:
    """A buffer of the grid (nn.Module types its attributes as Tensor | Module)."""
    assert isinstance(value, torch.Tensor)
    return value


def test_layout_follows_design() -> None:
    layout = grid_layout(EncodingConfig(), longest_extent=6.0)  # finest = 6 m / 2 cm
    assert layout.n_levels == 16 and layout.resolutions[0] == 16 and layout.resolutions[-1] == 300
    assert layout.growth == pytest.approx((300 / 16) ** (1 / 15))
    for level, res in enumerate(layout.resolutions):
        assert res == math.floor(16 * layout.growth**level + 1e-6)
        assert layout.dense[level] == ((res + 1) ** 3 <= 2**16)
        assert layout.sizes[level] == (min((res + 1) ** 3, 2**16))
    assert layout.dense[0] and not layout.dense[-1]
    assert layout.offsets == tuple(sum(layout.sizes[:i]) for i in range(16))


def test_layout_small_scene_and_one_level() -> None:
    small = grid_layout(EncodingConfig(voxel_size=0.5), longest_extent=1.0)
    assert set(small.resolutions) == {16} and small.growth == 1.0
    single = grid_layout(EncodingConfig(n_levels=1), longest_extent=1.0)
    assert single.resolutions == (50,)


@pytest.mark.parametrize("key,value", [("n_levels", 0), ("n_features", -1), ("voxel_size", 0.0),
                                       ("log2_table_size", 40), ("backend", "cuda-fast")])
def test_bad_encoding_config_raises(key: str, value: Any) -> None:
    with pytest.raises(ConfigError, match=key):
        grid_layout(dataclasses.replace(EncodingConfig(), **{key: value}), 1.0)


def _multilinear(p: torch.Tensor) -> torch.Tensor:
    """A function trilinear interpolation reproduces exactly. Shape: (..., 3) -> (..., 2)."""
    x, y, z = p.unbind(-1)
    f0 = 0.3 + 1.5 * x - 2.0 * y + 0.7 * z + 0.9 * x * y - 1.1 * y * z + 0.4 * x * z
    f1 = -0.2 + 2.5 * x * y * z - 0.5 * x
    return torch.stack((f0, f1), -1)


def _dense_grid(res: int) -> tuple[HashGrid, torch.Tensor]:
    cfg = EncodingConfig(n_levels=1, base_resolution=res, voxel_size=1.0 / res,
                         log2_table_size=12, backend="torch")
    grid = HashGrid(cfg, UNIT_BOUNDS).double()
    assert grid.layout.dense == (True,) and grid.layout.resolutions == (res,)
    v = torch.arange(res + 1, dtype=torch.float64)
    z, y, x = torch.meshgrid(v, v, v, indexing="ij")  # row = x + y (r+1) + z (r+1)^2
    vertices = torch.stack((x, y, z), -1).reshape(-1, 3) / res
    with torch.no_grad():
        _table(grid).copy_(_multilinear(vertices))
    return grid, vertices


def test_dense_level_is_exact_trilinear_interpolation() -> None:
    grid, vertices = _dense_grid(res=7)
    gen = torch.Generator().manual_seed(0)
    pts = torch.cat((torch.rand(300, 3, generator=gen, dtype=torch.float64), vertices[::13]))
    torch.testing.assert_close(grid(pts), _multilinear(pts), rtol=0, atol=1e-12)


def test_hashed_level_uses_the_primes() -> None:
    cfg = EncodingConfig(n_levels=2, base_resolution=4, voxel_size=1 / 40, log2_table_size=8,
                         init_scale=1.0, backend="torch")
    grid = HashGrid(cfg, UNIT_BOUNDS, generator=torch.Generator().manual_seed(3)).double()
    assert grid.layout.dense == (True, False) and grid.layout.resolutions == (4, 40)
    assert PRIMES == (1, 2654435761, 805459861)
    offset, res = grid.layout.offsets[1], 40
    for x, y, z in [(0, 0, 0), (1, 2, 3), (17, 39, 5), (40, 40, 40), (23, 0, 31)]:
        row = offset + ((x * 1) ^ (y * 2654435761) ^ (z * 805459861)) % 256
        unit = torch.tensor([[x, y, z]], dtype=torch.float64) / res
        torch.testing.assert_close(grid(unit)[0, 2:], _table(grid)[row].detach(), rtol=0, atol=1e-12)


def test_gradcheck_torch_reference() -> None:
    cfg = EncodingConfig(n_levels=2, n_features=2, base_resolution=3, voxel_size=1 / 9,
                         log2_table_size=6, init_scale=1.0)
    layout = grid_layout(cfg, 1.0)
    assert layout.dense == (True, False)
    gen = torch.Generator().manual_seed(4)
    table = torch.rand(layout.rows, 2, generator=gen, dtype=torch.float64).requires_grad_()
    # Interior points away from cell faces (the interpolation has kinks there).
    unit = (torch.tensor([[0.11, 0.52, 0.93], [0.4, 0.07, 0.61], [0.28, 0.86, 0.47]],
                         dtype=torch.float64)).requires_grad_()
    levels = layout.levels_tensor()
    assert torch.autograd.gradcheck(
        lambda u, t: hashgrid_torch(u, t, levels, layout.table_size), (unit, table))


def _parity_points(grid: HashGrid) -> torch.Tensor:
    """World points: random, on cell faces and corners of several levels, on and outside the bound."""
    gen = torch.Generator().manual_seed(5)
    lower, extent = _tensor(grid.lower).double(), _tensor(grid.extent).double()
    unit = [torch.rand(400, 3, generator=gen, dtype=torch.float64)]
    for res in grid.layout.resolutions[::3]:
        k = torch.randint(0, res + 1, (40, 3), generator=gen).double() / res
        face = torch.rand(40, 3, generator=gen, dtype=torch.float64)
        face[:, 0] = k[:, 0]
        unit += [k, face]  # corners, then points on an x-face
    unit.append(torch.tensor([[0.0, 0, 0], [1, 1, 1], [0, 1, 0.5]], dtype=torch.float64))
    unit.append(torch.tensor([[-0.3, 0.5, 0.5], [0.2, 1.7, 0.5], [2, -1, 3]], dtype=torch.float64))
    return lower + torch.cat(unit) * extent


@pytest.mark.parametrize("n_features", [2, 3])
@pytest.mark.parametrize("backend", available_backends())
def test_backend_parity_float64(backend: Backend, n_features: int) -> None:
    cfg = EncodingConfig(n_levels=6, n_features=n_features, base_resolution=4, voxel_size=0.05,
                         log2_table_size=10, init_scale=1.0)
    bounds = torch.tensor([[-1.0, 0.0, -0.5], [2.0, 1.5, 1.0]])
    grids = {name: HashGrid(dataclasses.replace(cfg, backend=name), bounds,
                            generator=torch.Generator().manual_seed(6)).double()
             for name in ("torch", backend)}
    assert any(grids["torch"].layout.dense) and not all(grids["torch"].layout.dense)
    pts = _parity_points(grids["torch"])
    grad = torch.randn(pts.shape[0], grids["torch"].out_dim, dtype=torch.float64,
                       generator=torch.Generator().manual_seed(7))
    results = {}
    for name, grid in grids.items():
        assert grid.resolve_backend(pts) == name
        p = pts.clone().requires_grad_()
        out = grid(p)
        g_pts, g_table = torch.autograd.grad(out, (p, _table(grid)), grad)
        results[name] = (out, g_pts, g_table)
    ref, got = results["torch"], results[backend]
    torch.testing.assert_close(got[0], ref[0], rtol=0, atol=1e-13)
    torch.testing.assert_close(got[2], ref[2], rtol=0, atol=1e-12)
    torch.testing.assert_close(got[1], ref[1], rtol=1e-11, atol=1e-10)
    outside = slice(-3, None)
    assert bool((ref[1][outside] == 0).any(dim=1).all())  # clamped axes get no gradient


@pytest.mark.parametrize("backend", available_backends())
def test_backend_float32_and_points_only_gradient(backend: Backend) -> None:
    cfg = EncodingConfig(n_levels=4, base_resolution=4, voxel_size=0.02, log2_table_size=10,
                         init_scale=0.5, backend=backend)
    grid = HashGrid(cfg, UNIT_BOUNDS, generator=torch.Generator().manual_seed(8))
    ref = HashGrid(dataclasses.replace(cfg, backend="torch"), UNIT_BOUNDS,
                   generator=torch.Generator().manual_seed(8))
    _table(grid).requires_grad_(False)  # tracking: gradient to the points alone
    _table(ref).requires_grad_(False)
    pts = torch.rand(256, 3, generator=torch.Generator().manual_seed(9)).requires_grad_()
    (g,) = torch.autograd.grad(grid(pts).square().sum(), pts)
    (g_ref,) = torch.autograd.grad(ref(pts).square().sum(), pts)
    torch.testing.assert_close(g, g_ref, rtol=1e-4, atol=1e-5)


def test_tcnn_backend_skips_cleanly() -> None:
    from slamcore.field import backend_tcnn

    if backend_tcnn.importable():  # pragma: no cover - only with tiny-cuda-nn and a GPU
        pytest.skip("tinycudann present: covered by the GPU checks")
    with pytest.raises(ConfigError, match="tinycudann"):
        HashGrid(EncodingConfig(backend="tcnn"), UNIT_BOUNDS)


@pytest.mark.slow
def test_gradcheck_cpp_kernel(cpp_extension: object) -> None:
    from slamcore.field.backend_cpp import hashgrid_cpp

    cfg = EncodingConfig(n_levels=2, base_resolution=3, voxel_size=1 / 9, log2_table_size=6)
    layout = grid_layout(cfg, 1.0)
    gen = torch.Generator().manual_seed(10)
    table = torch.rand(layout.rows, 2, generator=gen, dtype=torch.float64).requires_grad_()
    unit = torch.tensor([[0.11, 0.52, 0.93], [0.4, 0.07, 0.61]], dtype=torch.float64)
    levels = layout.levels_tensor()
    assert torch.autograd.gradcheck(
        lambda u, t: hashgrid_cpp(u, t, levels, layout.table_size - 1),
        (unit.requires_grad_(), table))


@pytest.mark.parametrize("backend", available_backends())
@pytest.mark.parametrize("n", [0, 1, 257])
def test_backend_odd_batch_sizes(backend: Backend, n: int) -> None:
    cfg = EncodingConfig(n_levels=3, base_resolution=4, voxel_size=0.05, log2_table_size=8,
                         init_scale=1.0)
    grids = [HashGrid(dataclasses.replace(cfg, backend=b), UNIT_BOUNDS,
                      generator=torch.Generator().manual_seed(11)) for b in ("torch", backend)]
    pts = torch.rand(n, 3, generator=torch.Generator().manual_seed(12)).requires_grad_()
    outs = [g(pts) for g in grids]
    assert outs[1].shape == (n, 6)
    torch.testing.assert_close(outs[1], outs[0])
    (gp,) = torch.autograd.grad(outs[1].sum(), pts)
    assert gp.shape == (n, 3)
