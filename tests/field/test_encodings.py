"""One-blob encoding and normalisation to the bound: analytic values and backend parity."""

from __future__ import annotations

from types import ModuleType

import pytest
import torch

from slamcore.errors import ConfigError
from slamcore.field.backend_cpp import oneblob_cpp
from slamcore.field.encoding import OneBlob, check_bounds, normalize_points, oneblob, quartic_cdf


def test_quartic_cdf_analytic() -> None:
    u = torch.tensor([-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 3.0], dtype=torch.float64)
    # Integral of 15/16 (1 - t^2)^2 from -1 to 0.5 is 0.5 + 15/16 (0.5 - 1/12 + 1/160).
    half = 0.5 + 15 / 16 * (0.5 - 2 / 3 * 0.125 + 0.2 * 0.03125)
    expected = torch.tensor([0.0, 0.0, 1 - half, 0.5, half, 1.0, 1.0], dtype=torch.float64)
    torch.testing.assert_close(quartic_cdf(u), expected)


def test_oneblob_bin_centre_values() -> None:
    # x at the centre of bin 1 of 4 bins: the kernel (radius one bin) covers half of bins 0
    # and 2 beyond the bin edges at 1/4 and 2/4: mass beyond t = 0.5 on each side.
    x = torch.tensor([[0.375]], dtype=torch.float64)
    tail = 1 - (0.5 + 15 / 16 * (0.5 - 2 / 3 * 0.125 + 0.2 * 0.03125))
    expected = torch.tensor([[tail, 1 - 2 * tail, tail, 0.0]], dtype=torch.float64)
    torch.testing.assert_close(oneblob(x, 4), expected)


def test_oneblob_bin_edge_and_bound_values() -> None:
    x = torch.tensor([[0.25, 0.0, 1.0]], dtype=torch.float64)
    out = oneblob(x, 4).reshape(3, 4)
    torch.testing.assert_close(out[0], torch.tensor([0.5, 0.5, 0.0, 0.0], dtype=torch.float64))
    # At the bound the mass beyond 0 (or 1) folds into the first (or last) bin.
    tail = 1 - (0.5 + 15 / 16 * (1 - 2 / 3 + 0.2))  # zero: the kernel reaches exactly one bin
    torch.testing.assert_close(out[1], torch.tensor([1.0 - tail, tail, 0, 0], dtype=torch.float64))
    torch.testing.assert_close(out[2], torch.tensor([0, 0, tail, 1.0 - tail], dtype=torch.float64))


def test_oneblob_layout_and_partition_of_unity() -> None:
    gen = torch.Generator().manual_seed(0)
    x = torch.rand(100, 3, generator=gen, dtype=torch.float64)
    out = oneblob(x, 16)
    assert out.shape == (100, 48)
    torch.testing.assert_close(out.reshape(100, 3, 16).sum(-1), torch.ones(100, 3, dtype=torch.float64))
    assert bool((out >= -1e-12).all())  # up to rounding of the CDF at +-1
    # Axis-major: the second axis' bins come from x[:, 1] alone.
    torch.testing.assert_close(out[:, 16:32], oneblob(x[:, 1:2], 16))


def test_normalize_clamps_outside_points() -> None:
    bounds = torch.tensor([[0.0, -1.0, 2.0], [2.0, 1.0, 6.0]])
    b = check_bounds(bounds)
    pts = torch.tensor([[1.0, 0.0, 4.0], [-5.0, 0.5, 10.0], [2.0, -1.0, 2.0]])
    unit = normalize_points(pts, b[0].float(), (b[1] - b[0]).float())
    expected = torch.tensor([[0.5, 0.5, 0.5], [0.0, 0.75, 1.0], [1.0, 0.0, 0.0]])
    torch.testing.assert_close(unit, expected)


@pytest.mark.parametrize("bounds", [torch.zeros(2, 3), torch.zeros(3, 2),
                                    torch.tensor([[0.0, 0, 0], [1, float("nan"), 1]])])
def test_bad_bounds_raise(bounds: torch.Tensor) -> None:
    with pytest.raises(ConfigError, match="bound"):
        OneBlob(bounds, 16)


def test_bad_bins_raise() -> None:
    with pytest.raises(ConfigError, match="oneblob_bins"):
        OneBlob(torch.tensor([[0.0, 0, 0], [1, 1, 1]]), 0)


def test_oneblob_gradient_to_points() -> None:
    gen = torch.Generator().manual_seed(1)
    x = (0.05 + 0.9 * torch.rand(6, 3, generator=gen, dtype=torch.float64)).requires_grad_()
    assert torch.autograd.gradcheck(lambda t: oneblob(t, 8), (x,))


def test_cpp_oneblob_matches_torch(cpp_extension: ModuleType) -> None:
    gen = torch.Generator().manual_seed(2)
    x = torch.rand(500, 3, generator=gen, dtype=torch.float64)
    x[:4] = torch.tensor([0.0, 1.0, 0.5, 0.25], dtype=torch.float64).unsqueeze(-1)
    x.requires_grad_()
    grad = torch.randn(500, 48, generator=gen, dtype=torch.float64)
    ref = oneblob(x, 16)
    out = oneblob_cpp(x, 16)
    torch.testing.assert_close(out, ref, rtol=0, atol=1e-14)
    (g_ref,) = torch.autograd.grad(ref, x, grad)
    (g_out,) = torch.autograd.grad(out, x, grad)
    torch.testing.assert_close(g_out, g_ref, rtol=1e-12, atol=1e-12)
    x32 = x.detach().float()
    torch.testing.assert_close(oneblob_cpp(x32, 16), oneblob(x32, 16), rtol=0, atol=1e-6)
