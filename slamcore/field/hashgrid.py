"""The multiresolution hash grid encoding (Instant-NGP, as used by Co-SLAM).

Level l has resolution r_l = floor(base * b^l) cells per axis with growth
b = (finest / base)^(1 / (L - 1)), finest = ceil(longest bound extent / voxel_size) (at least
`base`; with one level the grid has the finest resolution). A level whose (r + 1)^3 vertices fit
the table is indexed densely (x + y (r+1) + z (r+1)^2); the others are hashed,
(x * 1 ^ y * 2654435761 ^ z * 805459861) mod T, T = 2^log2_table_size. All levels live in one
(rows, F) parameter, initialised U(-init_scale, init_scale). Features are the trilinear
interpolation of the 8 corners of the point's cell.

Backends (`EncodingConfig.backend`): `torch` (pure PyTorch reference, any device, autograd),
`cpp` (fused C++/OpenMP CPU kernel, see backend_cpp), `tcnn` (tiny-cuda-nn, GPU, own parameter
layout), `auto` = tcnn when importable and the input is on a GPU, else cpp for CPU input when
it builds, else torch. Points outside the bound are clamped (see encoding.py).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from slamcore.config.sections import EncodingConfig
from slamcore.errors import ConfigError
from slamcore.field import backend_tcnn
from slamcore.field.backend_cpp import cpp_or_torch, hashgrid_cpp
from slamcore.field.encoding import Encoding

_LOG = logging.getLogger(__name__)

PRIMES: tuple[int, int, int] = (1, 2654435761, 805459861)
BACKENDS: tuple[str, ...] = ("auto", "torch", "cpp", "tcnn")


@dataclass(frozen=True)
class GridLayout:
    """Where each level lives in the table. Convention: resolution in cells per axis."""

    resolutions: tuple[int, ...]
    offsets: tuple[int, ...]
    sizes: tuple[int, ...]
    dense: tuple[bool, ...]
    n_features: int
    table_size: int
    growth: float

    @property
    def n_levels(self) -> int:
        return len(self.resolutions)

    @property
    def rows(self) -> int:
        return self.offsets[-1] + self.sizes[-1]

    def levels_tensor(self) -> Tensor:
        """Shape: (L, 3) int64 rows of (resolution, row offset, dense flag)."""
        rows = [(r, o, int(d)) for r, o, d in zip(self.resolutions, self.offsets, self.dense)]
        return torch.tensor(rows, dtype=torch.int64)


def _check_config(cfg: EncodingConfig) -> None:
    for key in ("n_levels", "n_features", "base_resolution", "log2_table_size"):
        if getattr(cfg, key) <= 0:
            raise ConfigError(f"config key 'field.encoding.{key}' must be positive, "
                              f"got {getattr(cfg, key)}")
    if cfg.log2_table_size > 31:
        raise ConfigError(f"config key 'field.encoding.log2_table_size' must be at most 31, "
                          f"got {cfg.log2_table_size}")
    if cfg.voxel_size <= 0 or cfg.init_scale < 0:
        raise ConfigError("config keys 'field.encoding.voxel_size' must be positive and "
                          f"'init_scale' non-negative, got {cfg.voxel_size}, {cfg.init_scale}")
    if cfg.backend not in BACKENDS:
        raise ConfigError(f"config key 'field.encoding.backend': unknown backend '{cfg.backend}' "
                          f"(valid: {', '.join(BACKENDS)})")


def grid_layout(cfg: EncodingConfig, longest_extent: float) -> GridLayout:
    """Per-level resolutions and table rows. Convention: `longest_extent` in metres."""
    _check_config(cfg)
    n_levels, base = cfg.n_levels, cfg.base_resolution
    finest = max(base, math.ceil(longest_extent / cfg.voxel_size - 1e-6))
    growth = (finest / base) ** (1.0 / (n_levels - 1)) if n_levels > 1 else 1.0
    if n_levels == 1:
        resolutions = [finest]
    else:
        resolutions = [int(math.floor(base * growth**level + 1e-6)) for level in range(n_levels)]
        resolutions[-1] = finest
    table_size = 2**cfg.log2_table_size
    dense = [(r + 1) ** 3 <= table_size for r in resolutions]
    sizes = [(r + 1) ** 3 if d else table_size for r, d in zip(resolutions, dense)]
    offsets = [sum(sizes[:i]) for i in range(n_levels)]
    return GridLayout(tuple(resolutions), tuple(offsets), tuple(sizes), tuple(dense),
                      cfg.n_features, table_size, growth)


def corner_indices(cells: Tensor, resolutions: Tensor, dense: Tensor, offsets: Tensor,
                   table_size: int) -> Tensor:
    """Table rows of integer vertices, dense or hashed per level.

    Shape: cells (..., L, 3) int64 vertex coordinates; resolutions/dense/offsets (L,) -> (..., L).
    """
    x, y, z = cells.unbind(-1)
    stride = resolutions + 1
    dense_rows = x + y * stride + z * stride * stride
    hashed_rows = (x * PRIMES[0] ^ y * PRIMES[1] ^ z * PRIMES[2]) & (table_size - 1)
    return torch.where(dense, dense_rows, hashed_rows) + offsets


_CORNERS = torch.tensor([[k & 1, (k >> 1) & 1, k >> 2] for k in range(8)], dtype=torch.int64)


def hashgrid_torch(unit: Tensor, table: Tensor, levels: Tensor, table_size: int) -> Tensor:
    """Reference encoding: gather the 8 corners of every level, interpolate, autograd the rest.

    Shape: unit (N, 3) in [0, 1], table (rows, F), levels (L, 3) int64 of (resolution, row
    offset, dense flag) on the table's device -> (N, L*F).
    """
    device = table.device
    res, offsets, dense = levels[:, 0], levels[:, 1], levels[:, 2].bool()
    pos = unit.to(table.dtype).unsqueeze(1) * res.to(table.dtype).unsqueeze(-1)  # (N, L, 3)
    cell = torch.minimum(pos.detach().floor().long().clamp_min(0), (res - 1).unsqueeze(-1))
    frac = pos - cell.to(pos.dtype)
    corners = _CORNERS.to(device)
    rows = corner_indices(cell.unsqueeze(2) + corners, res.unsqueeze(-1), dense.unsqueeze(-1),
                          offsets.unsqueeze(-1), table_size)  # (N, L, 8)
    bits = corners.to(pos.dtype)  # (8, 3)
    f = frac.unsqueeze(2)  # (N, L, 1, 3)
    weights = (bits * f + (1 - bits) * (1 - f)).prod(-1)  # (N, L, 8)
    feats = table[rows]  # (N, L, 8, F)
    return (weights.unsqueeze(-1) * feats).sum(2).reshape(unit.shape[0], -1)


class HashGrid(Encoding):
    """Multiresolution hash grid over the scene bound. Shape: (N, 3) -> (N, L*F)."""

    def __init__(self, cfg: EncodingConfig, bounds: Tensor,
                 generator: torch.Generator | None = None) -> None:
        super().__init__(bounds)
        extent: Tensor = self.extent  # type: ignore[assignment]
        self.layout = grid_layout(cfg, float(extent.max()))
        self.backend = cfg.backend
        self.out_dim = self.layout.n_levels * self.layout.n_features
        self.register_buffer("levels", self.layout.levels_tensor(), persistent=False)
        self.tcnn: nn.Module | None = None
        if cfg.backend == "tcnn" or (cfg.backend == "auto" and backend_tcnn.importable()):
            self.tcnn = backend_tcnn.make_encoding(self.layout, cfg)
            self.table = None
        else:
            table = torch.empty(self.layout.rows, self.layout.n_features)
            table.uniform_(-cfg.init_scale, cfg.init_scale, generator=generator)
            self.table = nn.Parameter(table)

    def resolve_backend(self, unit: Tensor) -> str:
        """The backend that encodes `unit` (rule in the module docstring)."""
        if self.tcnn is not None:
            if unit.device.type == "cpu":
                raise ConfigError("the tcnn hash-grid backend needs points on a GPU device")
            return "tcnn"
        return cpp_or_torch(self.backend, unit.device)

    def encode_unit(self, unit: Tensor) -> Tensor:
        backend = self.resolve_backend(unit)
        if backend == "tcnn":
            assert self.tcnn is not None
            return self.tcnn(unit).to(unit.dtype)
        assert self.table is not None
        levels: Tensor = self.levels  # type: ignore[assignment]
        if backend == "cpp":
            return hashgrid_cpp(unit, self.table, levels, self.layout.table_size - 1)
        return hashgrid_torch(unit, self.table, levels, self.layout.table_size)
