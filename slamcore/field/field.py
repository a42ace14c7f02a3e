"""The neural scene field: hash grid + one-blob encodings, SDF and colour decoders (Co-SLAM).

SDF decoder: [hash features (L*F) + one-blob (3*bins)] -> 1 + geo_features; output 0 is the
SDF in truncation units, returned in metres (times `FieldConfig.truncation`). Colour decoder:
[one-blob + geo features] -> 3, sigmoid. Device and dtype follow `.to()`.
"""

from __future__ import annotations

from collections.abc import Mapping
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor, nn

from slamcore.config.sections import FieldConfig
from slamcore.field.backend_cpp import encode_cpp
from slamcore.field.decoders import color_decoder, color_rule, sdf_decoder
from slamcore.field.encoding import OneBlob
from slamcore.field.hashgrid import HashGrid
from slamcore.field.protocol import FieldSample


@dataclass(frozen=True)
class FieldParameters:
    """Optimiser groups: the grid table(s) and the decoder weights (the mapper gives the
    decoder its weight decay)."""

    grid: list[nn.Parameter]
    decoder: list[nn.Parameter]


@dataclass(frozen=True)
class FieldDescription:
    """The architecture, as recorded in a run's manifest. Convention: resolutions in cells."""

    backend: str
    n_levels: int
    n_features: int
    resolutions: tuple[int, ...]
    log2_table_size: int
    oneblob_bins: int
    sdf_decoder: str
    color_decoder: str
    decoder_name: str
    activation: str
    color_activation: str
    truncation_m: float
    mlp_bf16: bool
    grid_parameters: int
    decoder_parameters: int

    def __str__(self) -> str:
        return (f"hash grid {self.n_levels}x{self.n_features} (2^{self.log2_table_size}, "
                f"res {self.resolutions[0]}..{self.resolutions[-1]}, {self.backend}) + one-blob "
                f"{self.oneblob_bins}; sdf {self.sdf_decoder}; colour {self.color_decoder}; "
                f"{self.grid_parameters + self.decoder_parameters} parameters")


def state_bounds(state: Mapping[str, Any]) -> Tensor | None:
    """The bounds a field's state dict was saved with (None for a layout without them).
    Shape: (2, 3)."""
    lower, extent = state.get("grid.lower"), state.get("grid.extent")
    if not isinstance(lower, Tensor) or not isinstance(extent, Tensor):
        return None
    return torch.stack([lower, lower + extent]).float()


@dataclass(frozen=True)
class _Encoded:
    """Shape: both (N, L*F + 3*bins): [hash features | one-blob]; `split` = L*F."""

    both: Tensor
    split: int

    @property
    def blob(self) -> Tensor:
        return self.both[:, self.split:]


class SceneField(nn.Module):
    """SDF (metres) and colour over world points; implements SceneFieldProtocol.

    Convention: points in metres, world frame; bounds (2, 3) min/max corners in metres.
    """

    def __init__(self, cfg: FieldConfig, bounds: Tensor,
                 generator: torch.Generator | None = None) -> None:
        super().__init__()
        self.cfg = cfg
        self.grid = HashGrid(cfg.encoding, bounds, generator)
        self.blob = OneBlob(bounds, cfg.encoding.oneblob_bins, cfg.encoding.backend)
        self.sdf_net = sdf_decoder(cfg.decoder, self.grid.out_dim + self.blob.out_dim, generator)
        self.color_net = color_decoder(cfg.decoder, self.blob.out_dim, generator)

    def _dtype(self) -> torch.dtype:
        return self.sdf_net.net[0].weight.dtype  # type: ignore[return-value]

    @property
    def bounds(self) -> Tensor:
        """The box the encodings are normalised to. Shape: (2, 3) min / max corners, metres."""
        lower: Tensor = self.grid.lower  # type: ignore[assignment]
        extent: Tensor = self.grid.extent  # type: ignore[assignment]
        return torch.stack([lower, lower + extent])

    def rebound(self, bounds: Tensor, generator: torch.Generator | None = None) -> None:
        """New encodings over `bounds` (the hash grid's features start afresh, as at
        construction; the decoders keep their weights): the field's extent follows the
        data. The parameters change: an optimiser over the old ones must be rebuilt."""
        device = self.bounds.device
        self.grid = HashGrid(self.cfg.encoding, bounds, generator).to(device)
        self.blob = OneBlob(bounds, self.cfg.encoding.oneblob_bins,
                            self.cfg.encoding.backend).to(device)

    def load_state_dict(self, state_dict: Mapping[str, Any], strict: bool = True,
                        assign: bool = False) -> Any:
        """As nn.Module's, over the bounds the state was saved with (a grown field)."""
        saved = state_bounds(state_dict)
        if saved is not None and not torch.equal(saved, self.bounds.to(saved)):
            self.rebound(saved)
        return super().load_state_dict(state_dict, strict, assign)

    def _mlp_context(self, points: Tensor) -> AbstractContextManager[object]:
        if not self.cfg.mlp_bf16:
            return nullcontext()
        return torch.autocast(device_type=points.device.type, dtype=torch.bfloat16)

    def _encode(self, points: Tensor) -> _Encoded:
        """Both encodings of points normalised once; fused in one kernel when both run cpp."""
        unit = self.grid.normalize(points.to(self._dtype()))
        table = self.grid.table
        fused = (table is not None and self.grid.resolve_backend(unit) == "cpp"
                 and self.blob.resolve_backend(unit) == "cpp")
        if fused:
            assert table is not None
            levels: Tensor = self.grid.levels  # type: ignore[assignment]
            both = encode_cpp(unit, table, levels, self.grid.layout.table_size - 1,
                              self.blob.bins)
            return _Encoded(both, self.grid.out_dim)
        return _Encoded(torch.cat((self.grid.encode_unit(unit), self.blob.encode_unit(unit)), -1),
                        self.grid.out_dim)

    def _sdf_head(self, enc: _Encoded, out_dtype: torch.dtype) -> Tensor:
        """Shape: -> (N, 1 + geo) with column 0 the SDF in truncation units."""
        with self._mlp_context(enc.both):
            out = self.sdf_net(enc.both)
        return out.to(out_dtype)

    def query(self, points: Tensor) -> FieldSample:
        """Shape: points (N, 3) -> FieldSample(sdf (N,) metres, color (N, 3) in [0, 1])."""
        enc = self._encode(points)
        head = self._sdf_head(enc, points.dtype)
        # split (one backward concatenation) rather than two slices (two zero-filled copies)
        raw, geo = head.split((1, head.shape[1] - 1), dim=-1)
        with self._mlp_context(enc.both):
            logits = self.color_net(torch.cat((enc.blob, geo.to(enc.both.dtype)), dim=-1))
        color = torch.sigmoid(logits.to(points.dtype))
        return FieldSample(sdf=raw.squeeze(-1) * self.cfg.truncation, color=color)

    def warm_up(self, device: torch.device) -> None:
        """Resolve the encoding backends now, by one query without gradient: the C++ kernel
        is compiled on its first use (about 30 s, once per machine and kernel version), and a
        run's frame timing should not include that."""
        with torch.no_grad():
            self.query(torch.zeros(1, 3, dtype=self._dtype(), device=device))

    def sdf(self, points: Tensor) -> Tensor:
        """SDF alone (no colour decoder). Shape: (N, 3) -> (N,). Convention: metres."""
        return self._sdf_head(self._encode(points), points.dtype)[:, 0] * self.cfg.truncation

    def hash_features(self, points: Tensor) -> Tensor:
        """Hash-grid features (for the smoothness loss). Shape: (N, 3) -> (N, L*F)."""
        return self.grid(points.to(self._dtype()))

    def parameter_groups(self) -> FieldParameters:
        """Grid parameters apart from decoder parameters."""
        grid = [p for p in self.grid.parameters() if p.requires_grad]
        decoder = [p for net in (self.sdf_net, self.color_net) for p in net.parameters()]
        return FieldParameters(grid=grid, decoder=decoder)

    def describe(self) -> FieldDescription:
        """The architecture and parameter counts."""
        groups = self.parameter_groups()
        enc, dec, layout = self.cfg.encoding, self.cfg.decoder, self.grid.layout
        return FieldDescription(
            backend=enc.backend, n_levels=layout.n_levels, n_features=layout.n_features,
            resolutions=layout.resolutions, log2_table_size=enc.log2_table_size,
            oneblob_bins=enc.oneblob_bins, sdf_decoder=self.sdf_net.describe(),
            color_decoder=self.color_net.describe(), decoder_name=dec.name,
            activation=dec.activation, color_activation=color_rule(dec),
            truncation_m=self.cfg.truncation,
            mlp_bf16=self.cfg.mlp_bf16,
            grid_parameters=sum(p.numel() for p in groups.grid),
            decoder_parameters=sum(p.numel() for p in groups.decoder))
