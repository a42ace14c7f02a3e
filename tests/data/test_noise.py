"""The sensor-noise model: statistics against its own formula, dropout, determinism, ranges."""

from __future__ import annotations

import numpy as np
import pytest

from slamcore.data.noise import (
    DepthNoiseModel,
    add_depth_noise,
    axial_sigma,
    disparity_step,
    grazing_angle,
    jitter_color,
    quantise_depth,
)
from slamcore.geometry.intrinsics import Intrinsics

INTR = Intrinsics(width=160, height=120, fx=131.25, fy=131.25, cx=79.5, cy=59.5)


def _plane(z: float) -> np.ndarray:
    return np.full((INTR.height, INTR.width), z, dtype=np.float32)


def _slanted(angle: float, z0: float = 2.0) -> np.ndarray:
    """Depth of the plane through (0, 0, z0) whose normal is tilted by `angle` about camera y."""
    u = np.arange(INTR.width)
    x = (u - INTR.cx) / INTR.fx
    z = z0 / (1 + np.tan(angle) * x)  # plane z = z0 - tan(angle) * X
    return np.tile(np.where(z > 0, z, 0.0), (INTR.height, 1)).astype(np.float32)


def test_output_type_range_and_invalid_stays_invalid() -> None:
    depth = _plane(2.0)
    depth[:, :40] = 0.0
    out = add_depth_noise(depth, INTR, np.random.default_rng(0))
    assert out.dtype == np.float32 and out.shape == depth.shape
    assert np.all(np.isfinite(out)) and out.min() >= 0.0
    assert np.all(out[:, :39] == 0.0)
    kept = out[out > 0]
    assert kept.min() >= 0.4 and kept.max() <= 10.0
    for z in (0.3, 11.0):  # outside the sensor's range
        assert not add_depth_noise(_plane(z), INTR, np.random.default_rng(0)).any()


@pytest.mark.parametrize("z", [0.8, 1.5, 3.0, 5.0])
def test_noise_std_follows_the_model(z: float) -> None:
    out = add_depth_noise(_plane(z), INTR, np.random.default_rng(1)).astype(np.float64)
    res = out[out > 0] - z
    # axial Gaussian then uniform-ish quantisation error (Sheppard): var = s^2 + q^2 / 12
    depth = np.array(z)
    expected = np.sqrt(axial_sigma(depth) ** 2 + disparity_step(depth) ** 2 / 12)
    assert res.std() == pytest.approx(expected, rel=0.12)
    assert abs(res.mean()) < 0.2 * expected  # zero-mean-ish


def test_noise_grows_with_depth_squared() -> None:
    stds = []
    for z in (1.0, 2.0, 4.0):
        out = add_depth_noise(_plane(z), INTR, np.random.default_rng(2)).astype(np.float64)
        stds.append((out[out > 0] - z).std())
    assert stds[0] < stds[1] < stds[2]
    assert stds[2] / stds[1] > 2.5  # close to quadratic, far above linear
    assert axial_sigma(np.array(0.4)) == pytest.approx(0.0012)
    assert axial_sigma(np.array(2.4)) == pytest.approx(0.0012 + 0.0019 * 4)


def test_quantisation_levels_are_disparity_steps() -> None:
    z = np.linspace(1.0, 3.0, 2001)
    q = quantise_depth(z)
    bf = DepthNoiseModel().baseline * DepthNoiseModel().focal
    disp = bf / q * 8
    np.testing.assert_allclose(disp, np.round(disp), atol=1e-6)
    assert np.abs(q - z).max() <= disparity_step(np.array(3.0)) / 2 * 1.01
    assert quantise_depth(np.zeros(3)).tolist() == [0.0, 0.0, 0.0]


def test_holes_appear_and_grow_at_grazing_angles() -> None:
    flat = add_depth_noise(_plane(2.0), INTR, np.random.default_rng(3))
    flat_drop = (flat == 0).mean()
    assert 0.0 < flat_drop < 0.2
    steep = _slanted(np.deg2rad(84.0))
    assert np.degrees(grazing_angle(steep.astype(np.float64), INTR)[60, 80]) == pytest.approx(
        84.0, abs=1.0)
    out = add_depth_noise(steep, INTR, np.random.default_rng(3))
    assert ((out == 0) & (steep > 0)).sum() / (steep > 0).sum() > flat_drop + 0.2


def test_depth_edges_lose_pixels() -> None:
    depth = _plane(3.0)
    depth[:, 80:] = 1.0
    drops = np.zeros(INTR.width)
    for seed in range(5):
        drops += (add_depth_noise(depth, INTR, np.random.default_rng(seed)) == 0).mean(axis=0)
    assert drops[79:81].mean() / 5 > 0.9  # both sides of the step
    assert drops[20:60].mean() / 5 < 0.2


def test_depth_noise_is_deterministic_given_the_generator() -> None:
    depth = _slanted(np.deg2rad(40.0))
    a = add_depth_noise(depth, INTR, np.random.default_rng(9))
    b = add_depth_noise(depth, INTR, np.random.default_rng(9))
    c = add_depth_noise(depth, INTR, np.random.default_rng(10))
    assert a.tobytes() == b.tobytes() and a.tobytes() != c.tobytes()


def test_jitter_color_range_determinism_and_sensor_noise() -> None:
    rgb = np.full((120, 160, 3), 0.5, dtype=np.float32)
    a = jitter_color(rgb, np.random.default_rng(4))
    b = jitter_color(rgb, np.random.default_rng(4))
    assert a.dtype == np.float32 and a.shape == rgb.shape
    assert a.tobytes() == b.tobytes()
    assert 0.0 <= a.min() and a.max() <= 1.0
    assert 0.35 < a.mean() < 0.7  # exposure jitter is moderate
    # adjacent-pixel differences see the white noise only: std(diff) = sqrt(2) sigma
    sigma = np.diff(a.astype(np.float64), axis=1).std() / np.sqrt(2)
    assert sigma == pytest.approx(np.sqrt(4e-4 * a.mean() + 0.004**2), rel=0.15)
    means = [jitter_color(rgb, np.random.default_rng(s)).mean(axis=(0, 1)) for s in range(6)]
    assert np.ptp(np.array(means), axis=0).min() > 0.005  # exposure / white balance vary
    sat = jitter_color(np.ones_like(rgb), np.random.default_rng(5))
    assert sat.max() <= 1.0 and sat.min() >= 0.0
