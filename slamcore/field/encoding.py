"""Encodings of world points: the shared interface, normalisation to the bound, one-blob.

Every encoding maps world points (metres) to features. Points are normalised to the unit
cube of the scene bound once (`Encoding.normalize`) and the features computed from the unit
points (`Encoding.encode_unit`); the field normalises once and feeds both of its encodings.

Convention: points OUTSIDE the bound are clamped to its surface (the unit cube [0, 1]^3)
before encoding, so they get the features of the nearest bound point and no gradient along
the clamped axes.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from slamcore.errors import ConfigError
from slamcore.field.backend_cpp import cpp_or_torch, oneblob_cpp


def check_bounds(bounds: Tensor) -> Tensor:
    """Validate a scene bound; return it as a float64 CPU tensor.

    Shape: (2, 3): row 0 the minimum corner, row 1 the maximum corner.
    Convention: metres, world frame.
    """
    b = torch.as_tensor(bounds).detach().to("cpu", torch.float64)
    if b.shape != (2, 3):
        raise ConfigError(f"scene bound must be a (2, 3) min/max tensor, got shape {tuple(b.shape)}")
    if not bool(torch.isfinite(b).all()) or not bool((b[1] > b[0]).all()):
        raise ConfigError(f"scene bound must be finite with max > min on every axis, got {b.tolist()}")
    return b


def normalize_points(points: Tensor, lower: Tensor, extent: Tensor) -> Tensor:
    """World points -> unit cube of the bound, clamped to [0, 1].

    Shape: points (N, 3), lower (3,), extent (3,) -> (N, 3).
    Convention: unit = (p - min) / (max - min), per axis.
    """
    return ((points - lower) / extent).clamp(0.0, 1.0)


class Encoding(nn.Module):
    """Base class: world points -> features, via the unit cube of the bound.

    Subclasses implement `encode_unit` and set `out_dim`.
    """

    out_dim: int

    def __init__(self, bounds: Tensor) -> None:
        super().__init__()
        b = check_bounds(bounds)
        self.register_buffer("lower", b[0].to(torch.float32))
        self.register_buffer("extent", (b[1] - b[0]).to(torch.float32))

    def normalize(self, points: Tensor) -> Tensor:
        """Shape: (N, 3) world points -> (N, 3) in [0, 1] (clamped, see module docstring)."""
        lower: Tensor = self.lower  # type: ignore[assignment]
        extent: Tensor = self.extent  # type: ignore[assignment]
        return normalize_points(points, lower.to(points.dtype), extent.to(points.dtype))

    def encode_unit(self, unit: Tensor) -> Tensor:
        """Shape: (N, 3) unit-cube points -> (N, out_dim)."""
        raise NotImplementedError

    def forward(self, points: Tensor) -> Tensor:
        """Shape: (N, 3) world points -> (N, out_dim)."""
        return self.encode_unit(self.normalize(points))


def quartic_cdf(u: Tensor) -> Tensor:
    """CDF of the quartic (biweight) kernel K(u) = 15/16 (1 - u^2)^2 on [-1, 1].

    Shape: any -> same. Convention: u in kernel radii; 0 below -1, 1 above 1.
    """
    u = u.clamp(-1.0, 1.0)
    u2 = u * u
    return 0.5 + u * (15.0 / 16.0) * (1.0 - u2 * (2.0 / 3.0) + u2 * u2 * 0.2)


def oneblob(unit: Tensor, bins: int) -> Tensor:
    """One-blob encoding of unit-cube coordinates.

    Each coordinate x in [0, 1] is spread over `bins` bins of width 1/bins: bin k holds the
    mass of a quartic kernel of radius 1/bins centred at x that falls in [k/bins, (k+1)/bins];
    the mass beyond 0 and 1 goes to the first and last bin, so each axis sums to exactly 1.
    Shape: (N, D) -> (N, D * bins), axis-major (all bins of axis 0, then axis 1, ...).
    """
    n, dims = unit.shape
    edges = torch.arange(1, bins, device=unit.device, dtype=unit.dtype)
    # CDF of the kernel at the interior bin edges, in kernel radii: (edge/bins - x) * bins.
    cdf = quartic_cdf(edges - unit.unsqueeze(-1) * bins)
    zeros = cdf.new_zeros(n, dims, 1)
    ones = cdf.new_ones(n, dims, 1)
    full = torch.cat((zeros, cdf, ones), dim=-1)
    return (full[..., 1:] - full[..., :-1]).reshape(n, dims * bins)


class OneBlob(Encoding):
    """One-blob encoding of the three coordinates (no parameters). Shape: (N, 3) -> (N, 3*bins).

    `backend` as `EncodingConfig.backend`: cpp (compiled kernel) for CPU input under auto/cpp
    when it builds, else the torch version above.
    """

    def __init__(self, bounds: Tensor, bins: int, backend: str = "auto") -> None:
        super().__init__(bounds)
        self.backend = backend
        if bins <= 0:
            raise ConfigError(f"config key 'field.encoding.oneblob_bins' must be positive, got {bins}")
        self.bins = int(bins)
        self.out_dim = 3 * self.bins

    def resolve_backend(self, unit: Tensor) -> str:
        """"cpp" or "torch" for these points (see backend_cpp.cpp_or_torch)."""
        return cpp_or_torch(self.backend, unit.device)

    def encode_unit(self, unit: Tensor) -> Tensor:
        if self.resolve_backend(unit) == "cpp":
            return oneblob_cpp(unit, self.bins)
        return oneblob(unit, self.bins)
