"""The frame loop's bookkeeping and its checkpoint in the run folder: the ray chunk of the
keyframes added since the last one, state.pt (the authoritative cursor), poses.tum and the
manifest's progress, written in that order (directly or by `BackgroundWrites`), and the
restore that continues from them."""

from __future__ import annotations

import logging
import shutil
from collections.abc import Callable
from dataclasses import dataclass, replace
from dataclasses import field as dc_field
from pathlib import Path

import torch

from slamcore.checkpoint import Manifest, RunFolder, manifest_text, tensor_bytes
from slamcore.data.frame import Frame
from slamcore.formats.trajectory import Trajectory, tum_text, write_tum
from slamcore.slam.system import Mode, SlamSystem
from slamcore.utils.atomic import atomic_write_bytes
from slamcore.workflows.run.refine import discard

log = logging.getLogger(__name__)


#: `slam track` writes into this sub-folder of the run: the map (field, keyframes, poses,
#: state) stays as `slam map` left it, so `slam mesh RUN` still meshes the map.
TRACK_FOLDER = "track"


@dataclass
class LoopState:
    """Mutable bookkeeping of one job's frame loop."""

    next_frame: int = 0
    elapsed_s: float = 0.0
    frames_timed: int = 0
    first_frame_s: float = 0.0  # the first timed frame's seconds (it maps the field from scratch)
    dropped: int = 0
    refine_s: float = 0.0
    saved: int = 0  # frames (next_frame) the run folder's checkpoint holds
    ray_chunks: list[int] = dc_field(default_factory=list)  # first keyframe of each saved chunk
    rays_saved: int = 0  # keyframes whose rays are in the run folder's chunks
    frame: Frame | None = None  # the frame processed last (for observers)


def outputs_folder(run: RunFolder, mode: Mode) -> RunFolder:
    """Where a job writes its state, poses and timing: the run folder, or its track/."""
    return RunFolder(run.path / TRACK_FOLDER) if mode == Mode.TRACK else run


#: Writes bytes to a path atomically and returns the path (now, or queued: BackgroundWrites).
WriteFile = Callable[[Path, bytes], Path]


def save_checkpoint(run: RunFolder, manifest: Manifest, system: SlamSystem, loop: LoopState,
                    finished: bool, write: WriteFile = atomic_write_bytes) -> list[Path]:
    """Checkpoint: the new ray chunk, the state (authoritative cursor), then the user-facing
    files, each serialised here and handed to `write` in that order. A track job writes
    under track/ and leaves the map's progress cursor alone."""
    out = outputs_folder(run, system.mode)
    written = _save_ray_chunk(out, system, loop, write)
    state = {"system": system.state(keyframe_rays=False), "next_frame": loop.next_frame,
             "elapsed_s": loop.elapsed_s, "frames_timed": loop.frames_timed,
             "first_frame_s": loop.first_frame_s, "dropped": loop.dropped,
             "ray_chunks": list(loop.ray_chunks)}
    written.append(write(out.file(RunFolder.STATE), tensor_bytes(state)))
    traj = system.frame_trajectory()
    if traj is not None:
        written.append(write(out.poses_path, tum_text(out.poses_path, traj).encode()))
    if system.mode != Mode.TRACK:
        manifest.progress = replace(manifest.progress, last_frame=loop.next_frame - 1,
                                    frames_done=system.counters.processed, finished=finished)
        written.append(write(run.file(RunFolder.MANIFEST), manifest_text(manifest).encode()))
    return written


def save_stage_poses(out: RunFolder, name: str, traj: Trajectory | None) -> list[Path]:
    """`traj`, the poses before a stage that moves them, as `name` beside poses.tum (so the
    ATE `slam run` prints before that stage can be checked with evo); with None, the file
    of an earlier run is removed, since it would describe another run."""
    path = out.file(name)
    if traj is None:
        path.unlink(missing_ok=True)
        return []
    return [write_tum(path, traj)]


def save_poses_before_refinement(out: RunFolder, system: SlamSystem,
                                 traj: Trajectory | None) -> list[Path]:
    """The frame loop's poses `traj` (`system.frame_trajectory()` before the refinement), kept
    when the final refinement is about to move the keyframes; removed otherwise."""
    return save_stage_poses(out, RunFolder.BEFORE_REFINEMENT,
                            traj if system.refines_poses else None)


def ray_chunk_name(first: int) -> str:
    return f"{RunFolder.RAY_CHUNKS}/{first:06d}.pt"


def _save_ray_chunk(out: RunFolder, system: SlamSystem, loop: LoopState,
                    write: WriteFile) -> list[Path]:
    """The rays of the keyframes added since the last checkpoint, as one file of their own
    (stored rays never change): a checkpoint then writes only what is new, where rewriting
    every ray each time grew with the sequence. Written before state.pt, which lists them."""
    start = loop.rays_saved
    if start >= len(system.keyframes):
        return []
    folder = out.file(RunFolder.RAY_CHUNKS)
    if start == 0:  # a job's first chunk: no state lists an older one, wherever it came from
        shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True, exist_ok=True)
    path = write(out.file(ray_chunk_name(start)),
                 tensor_bytes(system.keyframes.ray_chunk(start)))
    loop.ray_chunks.append(start)
    loop.rays_saved = len(system.keyframes)
    return [path]


def restore_loop(run: RunFolder, mode: Mode, force: bool, system: SlamSystem,
                 device: torch.device) -> LoopState:
    """Resume from state.pt (run/map), or load the mapped field (track); `force` starts
    over from the first frame."""
    if mode == Mode.TRACK:
        system.field.load_state_dict(run.load_tensors("field.pt", device))
        return LoopState()
    if force:
        discard(run)  # a refinement saved part-way belongs to the run being redone
    if force or not run.file(RunFolder.STATE).is_file():
        return LoopState()
    state = run.load_tensors(RunFolder.STATE, device)
    chunks = list(state.get("ray_chunks", []))  # none: an older state.pt holds its rays
    system.load_state(state["system"], device,
                      [run.load_tensors(ray_chunk_name(k), device) for k in chunks])
    log.info("resuming %s at frame %d", run.path, state["next_frame"])
    # an older state.pt carried its rays: the next checkpoint saves all of them as chunks
    saved_rays = len(system.keyframes) if "ray_chunks" in state else 0
    return LoopState(state["next_frame"], state["elapsed_s"], state["frames_timed"],
                     state.get("first_frame_s", 0.0), state.get("dropped", 0),
                     saved=state["next_frame"], ray_chunks=chunks, rays_saved=saved_rays)


def loop_fps(loop: LoopState) -> float:
    """Frames per second of the timed frames (NaN before any)."""
    return loop.frames_timed / loop.elapsed_s if loop.elapsed_s > 0 else float("nan")


def fps_after_first(loop: LoopState) -> float:
    """The rate of the frames after the first, whose initial mapping weighs on a short
    sequence's `loop_fps` (NaN with fewer than two frames)."""
    rest = loop.elapsed_s - loop.first_frame_s
    return (loop.frames_timed - 1) / rest if loop.frames_timed > 1 and rest > 0 else float("nan")
