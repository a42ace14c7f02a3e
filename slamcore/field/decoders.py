"""The SDF and colour MLPs (DESIGN.md sections 5 and 6): bias-free linear layers with the
activations of a rule between them (see activations.py). A 1-layer network is one linear map.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from slamcore.config.sections import DecoderConfig
from slamcore.errors import ConfigError
from slamcore.field.activations import activation_names, make_activation


class MLP(nn.Module):
    """Bias-free multilayer perceptron. Shape: (N, in_dim) -> (N, out_dim).

    `n_layers` counts linear layers: in -> hidden -> ... -> hidden -> out.
    """

    def __init__(self, in_dim: int, hidden: int, n_layers: int, out_dim: int, rule: str,
                 generator: torch.Generator | None = None, key: str = "decoder") -> None:
        super().__init__()
        for what, value in (("hidden", hidden), ("layers", n_layers)):
            if value <= 0:
                raise ConfigError(f"config key 'field.decoder.{key}_{what}' must be positive, "
                                  f"got {value}")
        self.activations = activation_names(rule, n_layers)
        widths = [in_dim] + [hidden] * (n_layers - 1) + [out_dim]
        modules: list[nn.Module] = []
        for layer, act in enumerate(self.activations):
            linear = nn.Linear(widths[layer], widths[layer + 1], bias=False)
            bound = 1.0 / math.sqrt(widths[layer])  # torch's default Linear init
            with torch.no_grad():
                linear.weight.uniform_(-bound, bound, generator=generator)
            modules.append(linear)
            if act is not None:
                modules.append(make_activation(act))
        self.net = nn.Sequential(*modules)
        self.widths = tuple(widths)

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)

    def describe(self) -> str:
        """E.g. "80 -swish-> 32 -selu-> 32 -mish-> 32 -> 16"."""
        parts = [str(self.widths[0])]
        for act, width in zip(self.activations, self.widths[1:]):
            parts.append(f"-{act}-> {width}" if act else f"-> {width}")
        return " ".join(parts)


def sdf_decoder(cfg: DecoderConfig, in_dim: int,
                generator: torch.Generator | None = None) -> MLP:
    """[hash features + one-blob] -> 1 SDF (truncation units) + geo_features."""
    if cfg.geo_features < 0:
        raise ConfigError(f"config key 'field.decoder.geo_features' must be non-negative, "
                          f"got {cfg.geo_features}")
    return MLP(in_dim, cfg.sdf_hidden, cfg.sdf_layers, 1 + cfg.geo_features, cfg.activation,
               generator, key="sdf")


def color_decoder(cfg: DecoderConfig, blob_dim: int,
                  generator: torch.Generator | None = None) -> MLP:
    """[one-blob + geo features] -> 3 colour logits (sigmoid applied by the field)."""
    return MLP(blob_dim + cfg.geo_features, cfg.color_hidden, cfg.color_layers, 3,
               color_rule(cfg), generator, key="color")


def color_rule(cfg: DecoderConfig) -> str:
    """The colour network's activation rule: its own, or the SDF network's for "same"."""
    return cfg.activation if cfg.color_activation == "same" else cfg.color_activation
