"""Writing NumPy `.npz` archives that `np.load` reads as it reads `np.savez_compressed`'s,
compressed at a fast zlib level (why and what it costs: docs/decisions/keyframes-npz.md)."""

from __future__ import annotations

import zipfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from slamcore.utils.atomic import atomic_write

#: zlib level of the archive's members (numpy's own savez_compressed uses zlib's default, 6).
NPZ_COMPRESSION = 1


def write_npz(path: Path, arrays: Mapping[str, NDArray[np.generic]]) -> Path:
    """`arrays` as `path` (atomically), one `NAME.npy` member each, as `np.savez` names them."""

    def write(p: Path) -> None:
        with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED, compresslevel=NPZ_COMPRESSION,
                             allowZip64=True) as archive:
            for name, array in arrays.items():
                with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, np.asanyarray(array),
                                              allow_pickle=False)

    return atomic_write(Path(path), write)
