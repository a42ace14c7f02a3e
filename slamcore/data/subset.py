"""A frame subset of a prepared sequence, itself a prepared sequence (e.g. every 2nd of the
first 400 frames of a rendered Replica office0), so a study fits a machine's budget without
preparing the source again.

Convention: frames keep their timestamps and ground-truth poses (c2w, metres); they are
renumbered 0.. in the new folder; `preprocessing.frames` records the selection against the
source and `source_path` names it; `groundtruth_whole.tum` keeps the source's whole ground
truth (for Co-SLAM's fixed culling).
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

from slamcore.data.preprocess import parse_frame_range
from slamcore.data.sequence import GT_FILE, WHOLE_GT_FILE, Sequence, write_sequence
from slamcore.errors import DataError
from slamcore.formats.ply import read_ply


def subset_sequence(source: Path, out: Path, frames: str) -> Sequence:
    """Write the frames `START:STOP:STEP` (or `N`: the first N) of the prepared sequence
    `source` to `out` (atomic), with its ground truth and mesh; returns the new sequence.
    An `out` that already holds this very subset is reused; one holding anything else is an
    error naming it."""
    src = Sequence(source)
    selection = parse_frame_range(frames)
    indices = selection.indices(len(src))
    if not indices:
        raise DataError(f"--frames '{frames}' selects no frame of {source} ({len(src)} frames)")
    meta = dataclasses.replace(
        src.meta, n_frames=len(indices), source_path=str(Path(source).resolve()),
        preprocessing=dataclasses.replace(src.meta.preprocessing, frames=str(selection),
                                          source_frames=len(src)))
    out = Path(out)
    if (out / "sequence.json").is_file():
        existing = Sequence(out)
        if (existing.meta.source_path, existing.meta.preprocessing.frames, len(existing)) != (
                meta.source_path, str(selection), len(indices)):
            raise DataError(f"{out} already holds another sequence (frames "
                            f"{existing.meta.preprocessing.frames} of "
                            f"{existing.meta.source_path}); remove it or choose another folder")
        return existing
    mesh = read_ply(src.gt_mesh_path) if src.gt_mesh_path is not None else None
    write_sequence(out, meta, (src.frame(i) for i in indices), gt_mesh=mesh)
    whole = next((p for p in (Path(source) / WHOLE_GT_FILE, Path(source) / GT_FILE)
                  if p.is_file()), None)
    if whole is not None:
        shutil.copyfile(whole, out / WHOLE_GT_FILE)
    return Sequence(out)
