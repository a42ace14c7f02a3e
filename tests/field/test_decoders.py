"""Decoders: the activation rule, the registry, presets and bad sizes/names."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from torch import nn

from slamcore.config.choice import DecoderChoice
from slamcore.config.presets import DECODER_PRESETS, decoder_preset
from slamcore.config.sections import DecoderConfig
from slamcore.errors import ConfigError
from slamcore.field.activations import ACTIVATIONS, activation_names, make_activation
from slamcore.field.decoders import MLP, color_decoder, sdf_decoder


def _sequence(mlp: MLP) -> list[str]:
    kinds = {nn.Linear: "linear", nn.SiLU: "swish", nn.SELU: "selu", nn.Mish: "mish",
             nn.ReLU: "relu", nn.Tanh: "tanh"}
    return [kinds[type(m)] for m in mlp.net]


@pytest.mark.parametrize("layers,expected", [
    (2, ["linear", "swish", "linear"]),
    (4, ["linear", "swish", "linear", "selu", "linear", "mish", "linear"]),
    (5, ["linear", "swish", "linear", "selu", "linear", "mish", "linear", "selu", "linear"]),
])
def test_thesis_rule_sequence(layers: int, expected: list[str]) -> None:
    mlp = MLP(10, 8, layers, 4, "swish-selu-mish")
    assert _sequence(mlp) == expected
    assert all(m.bias is None for m in mlp.net if isinstance(m, nn.Linear))
    assert mlp.widths == (10, *([8] * (layers - 1)), 4)


@pytest.mark.slow
def test_single_activation_and_one_layer() -> None:
    assert activation_names("tanh", 3) == ("tanh", "tanh", None)
    one = MLP(5, 32, 1, 3, "relu")
    assert _sequence(one) == ["linear"] and one.widths == (5, 3)
    x = torch.randn(4, 5)
    linear = one.net[0]
    assert isinstance(linear, nn.Linear)
    torch.testing.assert_close(one(x), x @ linear.weight.T)


def test_activation_values() -> None:
    x = torch.linspace(-3, 3, 13, dtype=torch.float64)
    sp = torch.log1p(torch.exp(x))
    expected = {
        "swish": x * torch.sigmoid(x),
        "mish": x * torch.tanh(sp),
        "selu": torch.where(x > 0, 1.0507 * x, 1.0507 * 1.6733 * (torch.exp(x) - 1)),
        "softplus": sp,
        "leakyrelu": torch.where(x > 0, x, 0.01 * x),
        "relu": x.clamp_min(0),
    }
    for name, value in expected.items():
        torch.testing.assert_close(make_activation(name)(x), value, rtol=1e-4, atol=1e-4)
    assert set(ACTIVATIONS) == {"relu", "sigmoid", "tanh", "elu", "selu", "softplus", "swish",
                                "mish", "gelu", "leakyrelu"}


def test_unknown_activation_lists_valid_names() -> None:
    with pytest.raises(ConfigError, match="valid: swish-selu-mish, relu, sigmoid"):
        MLP(4, 4, 2, 1, "swishy")
    with pytest.raises(ConfigError, match="mish"):
        make_activation("nope")


@pytest.mark.parametrize("hidden,layers,key", [(0, 2, "sdf_hidden"), (32, 0, "sdf_layers"),
                                               (-4, 2, "sdf_hidden")])
def test_bad_sizes_raise(hidden: int, layers: int, key: str) -> None:
    cfg = dataclasses.replace(DecoderConfig(), sdf_hidden=hidden, sdf_layers=layers)
    with pytest.raises(ConfigError, match=key):
        sdf_decoder(cfg, 80)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(DECODER_PRESETS))
def test_every_preset_builds(name: str) -> None:
    cfg = decoder_preset(name)
    sdf, color = sdf_decoder(cfg, 80), color_decoder(cfg, 48)
    n_sdf = sum(isinstance(m, nn.Linear) for m in sdf.net)
    n_color = sum(isinstance(m, nn.Linear) for m in color.net)
    assert (n_sdf, n_color) == (cfg.sdf_layers, cfg.color_layers)
    assert sdf(torch.randn(3, 80)).shape == (3, 16)
    assert color(torch.randn(3, 48 + 15)).shape == (3, 3)


def test_alt_preset_shape_and_overrides() -> None:
    cfg = decoder_preset("swish-selu-mish-alt")
    assert sdf_decoder(cfg, 80).widths == (80, 128, 128, 128, 128, 16)
    assert color_decoder(cfg, 48).widths == (63, 128, 128, 3)
    cfg = DecoderChoice("relu", hidden=64, layers=3, color_layers=1).resolve(DecoderConfig())
    assert sdf_decoder(cfg, 80).widths == (80, 64, 64, 16)
    assert color_decoder(cfg, 48).widths == (63, 3)


def test_describe_names_the_layers() -> None:
    mlp = MLP(80, 32, 4, 16, "swish-selu-mish")
    assert mlp.describe() == "80 -swish-> 32 -selu-> 32 -mish-> 32 -> 16"


def test_seeded_init_is_reproducible() -> None:
    a = MLP(6, 8, 3, 2, "relu", generator=torch.Generator().manual_seed(0))
    b = MLP(6, 8, 3, 2, "relu", generator=torch.Generator().manual_seed(0))
    for pa, pb in zip(a.parameters(), b.parameters()):
        torch.testing.assert_close(pa, pb)


def test_thesis_section_7_methods_are_our_stated_reading() -> None:
    # "Our Method": hidden 32, 2 linear layers in both networks, SELU in the SDF network,
    # Mish in the colour network (the colour output's sigmoid is the field's).
    ours = decoder_preset("thesis")
    assert _sequence(sdf_decoder(ours, 80)) == ["linear", "selu", "linear"]
    assert _sequence(color_decoder(ours, 48)) == ["linear", "mish", "linear"]
    assert sdf_decoder(ours, 80).widths == (80, 32, 16)
    alt = decoder_preset("thesis-alt")
    assert _sequence(sdf_decoder(alt, 80)) == ["linear", *["selu", "linear"] * 4]
    assert _sequence(color_decoder(alt, 48)) == ["linear", *["mish", "linear"] * 2]
    assert sdf_decoder(alt, 80).widths == (80, 128, 128, 128, 128, 16)


def test_the_two_layer_rule_equals_plain_swish() -> None:
    # Under the equations' rule a 2-layer network keeps only Swish: the same network.
    torch.manual_seed(0)
    a, b = decoder_preset("swish-selu-mish-2"), decoder_preset("swish")
    gen_a, gen_b = torch.Generator().manual_seed(3), torch.Generator().manual_seed(3)
    x = torch.randn(16, 80)
    torch.testing.assert_close(sdf_decoder(a, 80, gen_a)(x), sdf_decoder(b, 80, gen_b)(x),
                               rtol=0, atol=0)
