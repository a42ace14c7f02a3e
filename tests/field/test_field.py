"""SceneField: units, ranges, gradients, parameter groups, description, dtype and backends."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
import torch
from torch import nn

from slamcore.config.presets import tiny
from slamcore.config.sections import Backend, FieldConfig
from slamcore.field.field import SceneField
from slamcore.field.protocol import FieldSample, SceneFieldProtocol
from tests.field.conftest import available_backends

BOUNDS = torch.tensor([[-1.0, -0.5, 0.0], [1.0, 1.5, 1.0]])


def _field(backend: Backend = "torch", **changes: Any) -> SceneField:
    cfg = tiny().field
    cfg = dataclasses.replace(cfg, encoding=dataclasses.replace(cfg.encoding, backend=backend),
                              **changes)
    return SceneField(cfg, BOUNDS, generator=torch.Generator().manual_seed(0))


def _points(n: int = 64) -> torch.Tensor:
    gen = torch.Generator().manual_seed(1)
    return BOUNDS[0] + torch.rand(n, 3, generator=gen) * (BOUNDS[1] - BOUNDS[0])


def test_query_units_and_ranges() -> None:
    field = _field(truncation=0.25)
    pts = _points()
    sample = field.query(pts)
    assert isinstance(sample, FieldSample)
    assert sample.sdf.shape == (64,) and sample.color.shape == (64, 3)
    assert bool(((sample.color >= 0) & (sample.color <= 1)).all())
    enc = torch.cat((field.grid(pts), field.blob(pts)), -1)
    raw = field.sdf_net(enc)[:, 0]  # truncation units
    torch.testing.assert_close(sample.sdf, 0.25 * raw)
    torch.testing.assert_close(field.sdf(pts), sample.sdf)
    protocol: SceneFieldProtocol = field
    assert protocol.sdf(pts).shape == (64,)


def test_colour_uses_geo_features() -> None:
    field = _field()
    pts = _points(8)
    base = field.query(pts).color
    last = field.sdf_net.net[-1]
    assert isinstance(last, nn.Linear)
    with torch.no_grad():
        last.weight[1:].mul_(3.0)  # change the geo features only
    assert not torch.allclose(field.query(pts).color, base)


def test_gradients_flow_to_points_and_parameters() -> None:
    field = _field()
    pts = _points().requires_grad_()
    sample = field.query(pts)
    (sample.sdf.sum() + sample.color.sum()).backward()
    assert pts.grad is not None and bool(pts.grad.abs().sum() > 0)
    groups = field.parameter_groups()
    for p in groups.grid + groups.decoder:
        assert p.grad is not None
    ids = {id(p) for p in groups.grid} | {id(p) for p in groups.decoder}
    assert ids == {id(p) for p in field.parameters()} and len(groups.grid) == 1


def test_hash_features_shape() -> None:
    field = _field()
    cfg = tiny().field.encoding
    assert field.hash_features(_points(10)).shape == (10, cfg.n_levels * cfg.n_features)


def test_describe_records_architecture() -> None:
    d = _field().describe()
    assert d.n_levels == 4 and d.oneblob_bins == 8 and d.backend == "torch"
    assert d.sdf_decoder == "32 -relu-> 16 -> 8" and d.color_decoder == "31 -relu-> 16 -> 3"
    assert d.grid_parameters == sum(s for s in _field().grid.layout.sizes) * 2
    assert "one-blob 8" in str(d)


def test_double_precision_follows_to() -> None:
    field = _field().double()
    sample = field.query(_points().double())
    assert sample.sdf.dtype == torch.float64 and sample.color.dtype == torch.float64


def test_bf16_mlps_stay_close() -> None:
    pts = _points()
    ref = _field().query(pts)
    low = _field(mlp_bf16=True).query(pts)
    assert low.sdf.dtype == torch.float32
    torch.testing.assert_close(low.color, ref.color, rtol=0, atol=2e-2)


@pytest.mark.slow
@pytest.mark.parametrize("backend", available_backends())
def test_backends_give_the_same_field(backend: Backend) -> None:
    pts = _points().double()
    ref, other = _field("torch").double(), _field(backend).double()
    grads = []
    for field in (ref, other):
        p = pts.clone().requires_grad_()
        sample = field.query(p)
        loss = (sample.sdf * torch.linspace(-1, 1, 64, dtype=torch.float64)).sum() + sample.color.square().sum()
        params = [p, *field.parameter_groups().grid, *field.parameter_groups().decoder]
        grads.append((sample, torch.autograd.grad(loss, params)))
    (a, ga), (b, gb) = grads
    torch.testing.assert_close(b.sdf, a.sdf, rtol=0, atol=1e-12)
    torch.testing.assert_close(b.color, a.color, rtol=0, atol=1e-12)
    for x, y in zip(gb, ga):  # points, table, decoder weights (fused cpp encode vs torch)
        torch.testing.assert_close(x, y, rtol=1e-10, atol=1e-10)


def test_default_config_builds() -> None:
    field = SceneField(FieldConfig(), torch.tensor([[-3.0, -3, -1.5], [3, 3, 1.5]]))
    assert field.grid.out_dim == 32 and field.blob.out_dim == 48
    assert field.grid.layout.resolutions[-1] == 300
