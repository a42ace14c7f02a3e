"""What renderers need from a scene field: the protocol that decouples render/ from field/."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from torch import Tensor


@dataclass(frozen=True)
class FieldSample:
    """Field values at points.

    Shape: sdf (N,), color (N, 3).
    Convention: sdf in metres (positive in front of surfaces, i.e. in free space); color in [0, 1].
    """

    sdf: Tensor
    color: Tensor


class SdfFieldProtocol(Protocol):
    """A signed distance field over world points (metres): what the SDF-only consumers
    (first-surface search, normals, frame-to-model alignment) need."""

    def sdf(self, points: Tensor) -> Tensor:
        """SDF alone (cheaper: no colour decoder). Shape: (N, 3) -> (N,)."""
        ...


class SceneFieldProtocol(SdfFieldProtocol, Protocol):
    """A signed distance + colour field over world points (metres)."""

    def query(self, points: Tensor) -> FieldSample:
        """Shape: points (N, 3) -> FieldSample with N values."""
        ...
