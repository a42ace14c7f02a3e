"""Which grid points are near something the cameras observed: the mesh is extracted only
there, so unobserved space (behind walls, below the floor, outside every view) yields no
surface. Built from back-projected depth points (for example the keyframes' stored rays).

Convention: metres, world frame; grid point (i, j, k) sits at origin + (i, j, k) * voxel.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import binary_dilation

from slamcore.errors import ConfigError


def observed_mask(points: NDArray[np.float64], origin: NDArray[np.float64], voxel: float,
                  shape: tuple[int, int, int], radius: float) -> NDArray[np.bool_]:
    """Grid points within about `radius` of an observed point (on a coarse grid of cells of
    `radius`, dilated by one cell, then looked up per fine grid point).

    Shape: points (M, 3) -> (nx, ny, nz) bool.
    """
    if radius <= 0 or voxel <= 0:
        raise ConfigError(f"observed radius and voxel must be positive, got {radius}, {voxel}")
    extent = np.asarray(shape, dtype=np.float64) * voxel
    coarse_shape = tuple(int(n) for n in np.ceil(extent / radius).astype(int) + 1)
    coarse = np.zeros(coarse_shape, dtype=bool)
    cells = np.floor((np.asarray(points, dtype=np.float64) - origin) / radius).astype(np.int64)
    inside = np.all((cells >= 0) & (cells < np.asarray(coarse_shape)), axis=1)
    coarse[tuple(cells[inside].T)] = True
    coarse = binary_dilation(coarse, structure=np.ones((3, 3, 3), dtype=bool))
    index = [np.minimum((np.arange(n) * voxel / radius).astype(np.int64), c - 1)
             for n, c in zip(shape, coarse_shape)]
    return coarse[np.ix_(*index)]
