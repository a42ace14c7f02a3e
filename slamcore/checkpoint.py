"""The run folder (DESIGN.md section 4): the on-disk format shared by track, map, mesh, eval.

Files: manifest.json (versions, resolved config, sequence + fingerprint, progress cursor),
state.pt (everything for exact resume, loaded with weights_only=True), field.pt (field
weights), poses.tum, keyframes.npz, timing.json, and later mesh.ply / metrics.json.
Every write is atomic (write beside, then rename).
"""

from __future__ import annotations

import dataclasses
import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from slamcore import __version__
from slamcore.config import SlamConfig, config_changes, drop_retired, from_dict, to_dict
from slamcore.errors import ConfigError, RunFolderError
from slamcore.formats.jsonfile import read_json_object
from slamcore.utils.atomic import atomic_write_bytes, atomic_write_text

FORMAT_VERSION = 1


@dataclass
class Progress:
    """Cursor: the last frame (sequence index) tracked and mapped, and the stages done."""

    last_frame: int = -1
    frames_done: int = 0
    stages_done: list[str] = field(default_factory=list)
    finished: bool = False


@dataclass
class Manifest:
    """manifest.json. `config` is the full resolved SlamConfig as plain data."""

    sequence: str
    fingerprint: str
    config: dict[str, Any]
    mode: str
    format_version: int = FORMAT_VERSION
    package_version: str = __version__
    device: str = ""
    architecture: dict[str, Any] = field(default_factory=dict)
    progress: Progress = field(default_factory=Progress)
    #: One entry per resume whose config differed: {"at_frame": n, "changes": {key: [old,
    #: new]}}; `config` is always the config in force now.
    resumes: list[dict[str, Any]] = field(default_factory=list)
    #: A camera run's device: source, name, serial, colour intrinsics, depth units (m per
    #: unit and units per metre), frame rate, whether rs.align ran, the recording's path.
    camera: dict[str, Any] = field(default_factory=dict)

    def slam_config(self) -> SlamConfig:
        return from_dict(SlamConfig, drop_retired(self.config))


def _manifest_from_json(data: Any, path: Path) -> Manifest:
    if not isinstance(data, dict):
        raise RunFolderError(f"{path}: malformed manifest (a JSON object expected, got "
                             f"{type(data).__name__}); start a new run folder")
    version = data.get("format_version")
    if version != FORMAT_VERSION:
        raise RunFolderError(
            f"{path}: run folder format version {version!r} is not supported "
            f"(this slam reads version {FORMAT_VERSION}); start a new run folder"
        )
    try:
        progress = Progress(**data.pop("progress"))
        manifest = Manifest(progress=progress, **data)
        if not isinstance(manifest.config, dict):
            raise TypeError("'config' is not an object")
        return manifest
    except (TypeError, KeyError) as exc:
        raise RunFolderError(f"{path}: malformed manifest ({exc})") from None


def manifest_text(manifest: Manifest) -> str:
    """manifest.json's text."""
    return json.dumps(dataclasses.asdict(manifest), indent=2, sort_keys=True) + "\n"


def tensor_bytes(obj: Any) -> bytes:
    """`obj` as torch.save writes it (a snapshot: later changes to its tensors are not in it)."""
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


class RunFolder:
    """A run folder on disk."""

    MANIFEST = "manifest.json"
    STATE = "state.pt"
    #: The keyframes' stored rays, saved once each in chunks that state.pt lists.
    RAY_CHUNKS = "keyframe_rays"
    #: The final refinement's part-way checkpoint (beside state.pt, which it continues;
    #: removed when the run finishes).
    REFINE = "refine.pt"
    #: The frame loop's poses, before the final refinement moved the keyframes (runs whose
    #: refinement refines poses).
    BEFORE_REFINEMENT = "poses_before_refinement.tum"
    #: The poses before the trajectory smoother moved the camera centres (`smoothing.enabled`).
    BEFORE_SMOOTHING = "poses_before_smoothing.tum"

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def file(self, name: str) -> Path:
        return self.path / name

    @property
    def poses_path(self) -> Path:
        return self.path / "poses.tum"

    @property
    def mesh_path(self) -> Path:
        return self.path / "mesh.ply"

    @property
    def field_path(self) -> Path:
        return self.path / "field.pt"

    @property
    def timing_path(self) -> Path:
        return self.path / "timing.json"

    @property
    def metrics_path(self) -> Path:
        return self.path / "metrics.json"

    def exists(self) -> bool:
        return (self.path / self.MANIFEST).is_file()

    def read_manifest(self) -> Manifest:
        path = self.path / self.MANIFEST
        if not path.is_file():
            raise RunFolderError(f"{self.path} is not a run folder (no {self.MANIFEST})")
        return _manifest_from_json(read_json_object(path, "run manifest", RunFolderError), path)

    def write_manifest(self, manifest: Manifest) -> Path:
        return atomic_write_text(self.path / self.MANIFEST, manifest_text(manifest))

    def save_tensors(self, name: str, obj: Any) -> Path:
        """torch.save to memory, then an atomic write (no torn file on a kill)."""
        return atomic_write_bytes(self.path / name, tensor_bytes(obj))

    def load_tensors(self, name: str, device: torch.device | str = "cpu") -> Any:
        path = self.path / name
        if not path.is_file():
            raise RunFolderError(f"{self.path} has no {name}")
        try:
            return torch.load(path, map_location=device, weights_only=True)
        except Exception as exc:  # noqa: BLE001 - torch raises several types for a corrupt file
            raise RunFolderError(f"{path} cannot be read: {exc}") from None

    def write_json(self, name: str, data: dict[str, Any]) -> Path:
        return atomic_write_text(self.path / name, json.dumps(data, indent=2, sort_keys=True)
                                 + "\n")


#: Settings that may differ on resume: they do not change what the saved state means
#: (dotted keys, or section prefixes ending in ".").
SAFE_ON_RESUME: tuple[str, ...] = ("system.device", "system.threads", "system.checkpoint_every",
                                   "system.refine_checkpoint_s", "system.background_writes",
                                   "mesh.", "eval.", "smoothing.", "camera.")


def _safe(key: str) -> bool:
    return any(key == s or (s.endswith(".") and key.startswith(s)) for s in SAFE_ON_RESUME)


def unsafe_changes(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Dotted keys that differ between two plain configs and change what a saved state
    means (not in `SAFE_ON_RESUME`)."""
    return [k for k in config_changes(old, new) if not _safe(k)]


def check_compatible(manifest: Manifest, cfg: SlamConfig, fingerprint: str,
                     run_path: Path, allow_changes: bool = False,
                     stage_only: bool = False) -> dict[str, list[Any]]:
    """Refuse to continue a run with another sequence or another config; return the changes.

    `field.*` (the model) may never change. In a resume, other keys may change only when they
    are in `SAFE_ON_RESUME` or `allow_changes` is set; `stage_only` (a new stage, e.g. track
    against the map) allows every key but the field's."""
    if manifest.fingerprint != fingerprint:
        raise RunFolderError(
            f"run folder {run_path} was made from another sequence ({manifest.sequence}); "
            "use a new -o folder"
        )
    changes = config_changes(to_dict(manifest.slam_config()), to_dict(cfg))
    model = [k for k in changes if k.startswith("field.")]
    if model:
        raise ConfigError(
            f"run folder {run_path} was made with different 'field' settings "
            f"({_describe(changes, model)}); resume it without changing them, or use a new "
            "-o folder")
    unsafe = [k for k in changes if not _safe(k)]
    if unsafe and not (allow_changes or stage_only):
        raise ConfigError(
            f"run folder {run_path} was made with other settings ({_describe(changes, unsafe)});"
            " resume with the same settings, pass --allow-changes to continue with the new "
            "ones (recorded in manifest.json 'resumes'), or use a new -o folder")
    return changes


def _describe(changes: dict[str, list[Any]], keys: list[str]) -> str:
    return ", ".join(f"{k}: {changes[k][0]!r} -> {changes[k][1]!r}" for k in keys[:6]) + (
        f" and {len(keys) - 6} more" if len(keys) > 6 else "")
