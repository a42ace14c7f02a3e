"""slamcore.formats.npz: archives np.load reads back exactly, compressed at the fast level."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from slamcore.formats.npz import write_npz


def test_np_load_reads_back_every_array_exactly(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    arrays: dict[str, NDArray[np.generic]] = {"poses": rng.normal(size=(5, 4, 4)).astype(np.float32),
                                             "keyframe": np.repeat(np.arange(5), 7), "empty": np.zeros((0, 3))}
    path = write_npz(tmp_path / "k.npz", arrays)
    with np.load(path) as back:
        assert sorted(back.files) == sorted(arrays)
        for name, array in arrays.items():
            assert back[name].dtype == array.dtype and np.array_equal(back[name], array)
    with zipfile.ZipFile(path) as archive:
        assert {i.compress_type for i in archive.infolist()} == {zipfile.ZIP_DEFLATED}


def test_it_compresses(tmp_path: Path) -> None:
    zeros = np.zeros(100_000, dtype=np.float32)  # 400 kB raw
    assert write_npz(tmp_path / "z.npz", {"zeros": zeros}).stat().st_size < zeros.nbytes / 50
