"""Analytic scene fields with exact SDFs (the oracles of the render tests).

Convention: metres, world frame; SDF positive in free space; colours in [0, 1].
"""

from __future__ import annotations

import torch
from torch import Tensor

from slamcore.field.protocol import FieldSample


class PlaneField:
    """The half-space z >= z0 is solid: sdf = z0 - z. Colour: constant."""

    def __init__(self, z0: float, color: tuple[float, float, float] = (0.2, 0.4, 0.6)) -> None:
        self.z0 = z0
        self.color = color
        self.calls = 0

    def sdf(self, points: Tensor) -> Tensor:
        return self.z0 - points[:, 2]

    def query(self, points: Tensor) -> FieldSample:
        self.calls += 1
        rgb = torch.tensor(self.color, dtype=points.dtype, device=points.device)
        return FieldSample(sdf=self.sdf(points), color=rgb.expand(len(points), 3))


class SphereField:
    """A solid ball: sdf = |p - c| - r. Colour: position mapped into [0, 1] (x, y, z)."""

    def __init__(self, center: tuple[float, float, float], radius: float) -> None:
        self.center = center
        self.radius = radius

    def sdf(self, points: Tensor) -> Tensor:
        c = torch.tensor(self.center, dtype=points.dtype, device=points.device)
        return (points - c).norm(dim=1) - self.radius

    def query(self, points: Tensor) -> FieldSample:
        return FieldSample(sdf=self.sdf(points), color=torch.sigmoid(points))


class TwoWallsField:
    """Two solid slabs across z: [z1, z1 + w] coloured red and [z2, z2 + w] coloured blue."""

    def __init__(self, z1: float, z2: float, width: float) -> None:
        self.z1, self.z2, self.width = z1, z2, width

    def sdf(self, points: Tensor) -> Tensor:
        z = points[:, 2]
        h = self.width / 2
        return torch.minimum((z - self.z1 - h).abs() - h, (z - self.z2 - h).abs() - h)

    def query(self, points: Tensor) -> FieldSample:
        back = (points[:, 2] > (self.z1 + self.z2) / 2).to(points.dtype)[:, None]
        red = torch.tensor([1.0, 0.0, 0.0], dtype=points.dtype, device=points.device)
        blue = torch.tensor([0.0, 0.0, 1.0], dtype=points.dtype, device=points.device)
        return FieldSample(sdf=self.sdf(points), color=red * (1 - back) + blue * back)


def sphere_depth(field: SphereField, origins: Tensor, dirs: Tensor) -> Tensor:
    """Ray parameter of the first hit of o + t d with the sphere, 0 where the ray misses
    (or only grazes it). Shape: (R, 3), (R, 3) -> (R,)."""
    oc = origins - torch.tensor(field.center, dtype=origins.dtype, device=origins.device)
    a, b = (dirs**2).sum(1), 2 * (oc * dirs).sum(1)
    c = (oc**2).sum(1) - field.radius**2
    disc = b * b - 4 * a * c
    t = (-b - disc.clamp_min(0).sqrt()) / (2 * a)
    return torch.where(disc > 0.05 * a, t, torch.zeros_like(t))
