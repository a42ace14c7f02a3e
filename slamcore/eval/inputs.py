"""Checks on evaluation inputs, with errors that name the file at fault.

Convention: metres; a mesh is named by its file path (or any label) in messages.
"""

from __future__ import annotations

import numpy as np

from slamcore.errors import EvaluationError
from slamcore.geometry.meshdata import TriangleMesh


def check_mesh(mesh: TriangleMesh, name: str) -> TriangleMesh:
    """Raise `EvaluationError` for an empty mesh, NaN/inf vertices or bad face indices."""
    if mesh.is_empty:
        raise EvaluationError(f"mesh {name} is empty ({len(mesh.vertices)} vertices, "
                              f"{len(mesh.faces)} faces): nothing to evaluate")
    bad = ~np.all(np.isfinite(mesh.vertices), axis=1)
    if bad.any():
        raise EvaluationError(f"mesh {name} has {int(bad.sum())} NaN or infinite vertices "
                              f"(first at index {int(np.argmax(bad))})")
    if mesh.faces.min() < 0 or mesh.faces.max() >= len(mesh.vertices):
        raise EvaluationError(f"mesh {name} has face indices outside its "
                              f"{len(mesh.vertices)} vertices")
    return mesh


def mesh_size(mesh: TriangleMesh) -> float:
    """Diagonal of the bounding box (metres)."""
    lo, hi = mesh.bounds()
    return float(np.linalg.norm(hi - lo))


def check_same_units(rec: TriangleMesh, gt: TriangleMesh, names: tuple[str, str],
                     max_ratio: float = 10.0) -> float:
    """Raise when the two meshes' sizes differ by more than `max_ratio` (mm against m...).

    Returns the size ratio rec / gt.
    """
    a, b = mesh_size(rec), mesh_size(gt)
    if a <= 0 or b <= 0:
        raise EvaluationError(f"mesh {names[0] if a <= 0 else names[1]} is degenerate "
                              "(all vertices at one point)")
    ratio = a / b
    if max_ratio > 0 and not (1 / max_ratio <= ratio <= max_ratio):
        raise EvaluationError(
            f"mesh {names[0]} ({a:.3g} m across) is {ratio:.3g}x the size of {names[1]} "
            f"({b:.3g} m across): different units (mm against m?) or a wrong file"
        )
    return ratio
