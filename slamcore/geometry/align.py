"""Umeyama / Horn alignment of point sets (used for ATE).

Convention: finds (s, R, t) minimising sum |dst - (s R src + t)|^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Similarity:
    """x -> scale * rotation @ x + translation."""

    rotation: NDArray[np.float64]
    translation: NDArray[np.float64]
    scale: float = 1.0

    def apply(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Shape: (N, 3) -> (N, 3)."""
        return self.scale * points @ self.rotation.T + self.translation

    def matrix(self) -> NDArray[np.float64]:
        m = np.eye(4)
        m[:3, :3] = self.scale * self.rotation
        m[:3, 3] = self.translation
        return m


def umeyama(src: NDArray[np.float64], dst: NDArray[np.float64], with_scale: bool = False
            ) -> Similarity:
    """Least-squares similarity (or rigid, `with_scale=False`) taking `src` onto `dst`.

    Shape: src, dst (N, 3), N >= 3 for a unique rotation.
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / len(src)
    u, d, vt = np.linalg.svd(cov)
    sign = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        sign[2, 2] = -1.0
    rot = u @ sign @ vt
    scale = 1.0
    if with_scale:
        var = (xs**2).sum() / len(src)
        scale = float(np.trace(np.diag(d) @ sign) / var) if var > 0 else 1.0
    trans = mu_d - scale * rot @ mu_s
    return Similarity(rotation=rot, translation=trans, scale=scale)
