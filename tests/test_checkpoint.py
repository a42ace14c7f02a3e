"""The run folder: manifest round trip, version check, torn-file safety of the state."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from slamcore.checkpoint import FORMAT_VERSION, Manifest, RunFolder
from slamcore.config import preset, to_dict
from slamcore.errors import ConfigError, RunFolderError


def _manifest() -> Manifest:
    return Manifest(sequence="/data/seq", fingerprint="abc", config=to_dict(preset("tiny")),
                    mode="slam")


def test_manifest_round_trips_with_the_full_config(tmp_path: Path) -> None:
    run = RunFolder(tmp_path)
    run.write_manifest(_manifest())
    again = run.read_manifest()
    assert again == _manifest()
    assert again.slam_config() == preset("tiny")


def test_a_manifest_with_a_retired_key_still_reads_but_an_unknown_key_does_not(
        tmp_path: Path) -> None:
    run = RunFolder(tmp_path)
    run.write_manifest(_manifest())
    data = json.loads((tmp_path / "manifest.json").read_text())
    data["config"]["system"]["mixed_precision"] = False  # written by earlier versions
    data["config"]["mesh"]["level"] = 0.0  # written before MeshConfig.level was removed
    data["config"]["mapping"]["pose_tether"] = 0.0  # before the odometry tether was retired
    (tmp_path / "manifest.json").write_text(json.dumps(data))
    assert run.read_manifest().slam_config() == preset("tiny")
    data["config"]["system"]["made_up"] = 1
    (tmp_path / "manifest.json").write_text(json.dumps(data))
    with pytest.raises(ConfigError, match="system.made_up"):
        run.read_manifest().slam_config()


def test_an_incompatible_format_version_is_refused(tmp_path: Path) -> None:
    run = RunFolder(tmp_path)
    run.write_manifest(_manifest())
    data = json.loads((tmp_path / "manifest.json").read_text())
    data["format_version"] = FORMAT_VERSION + 1
    (tmp_path / "manifest.json").write_text(json.dumps(data))
    with pytest.raises(RunFolderError, match="format version"):
        run.read_manifest()


def test_not_a_run_folder_and_a_corrupt_state_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(RunFolderError, match="not a run folder"):
        RunFolder(tmp_path / "nothing").read_manifest()
    run = RunFolder(tmp_path)
    run.save_tensors("state.pt", {"x": torch.arange(3)})
    assert torch.equal(run.load_tensors("state.pt")["x"], torch.arange(3))
    (tmp_path / "state.pt").write_bytes(b"torn")
    with pytest.raises(RunFolderError, match="cannot be read"):
        run.load_tensors("state.pt")
