"""The field's extent follows the data (`field.grow`): a sequence whose bounds hold only part
of what the camera sees grows them to hold its keyframes' points, the run resumes over the
grown bounds bit for bit, and its mesh is extracted over them; without growing, the run says
at which frame the view left the bounds."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
import torch

from slamcore.config import build_config
from slamcore.data.sequence import Sequence
from slamcore.field.field import SceneField, state_bounds
from slamcore.workflows.mesh import mesh_run
from slamcore.workflows.prepare.prepare import PrepareOptions, prepare
from slamcore.workflows.run.slam import SlamJob, run_job

#: A box around the first camera of the generator's warehouse, far smaller than the drive.
SMALL = "-6,-1,-0.25,-2.5,3,3"


@pytest.fixture(scope="module")
def boxed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("grow") / "seq"
    prepare("synthetic", out, options=PrepareOptions(frames="12", resize="80x60",
                                                     scene="warehouse", seed=0, bounds=SMALL))
    return out


def _cfg(grow: bool):  # type: ignore[no-untyped-def]
    return build_config("tiny", overrides=["system.threads=1", f"field.grow={str(grow).lower()}",
                                           "field.grow_iterations=10",
                                           "field.grow_padding=0.1",  # grows at frames 0 and 5
                                           "mapping.final_iterations=0"])


def test_bounds_grow_to_hold_the_keyframes_points(boxed: Path, tmp_path: Path,
                                                  caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO)
    summary = run_job(SlamJob(boxed, tmp_path / "run", _cfg(True), "slam"))
    assert summary.finished
    assert "outside the field's bounds: growing them" in caplog.text
    state = torch.load(tmp_path / "run" / "field.pt", weights_only=True)
    grown = state_bounds(state)
    assert grown is not None
    small = torch.tensor([[-6.0, -1.0, -0.25], [-2.5, 3.0, 3.0]])
    assert (grown[0] <= small[0]).all() and (grown[1] >= small[1]).all()
    assert (grown[1] - grown[0] > small[1] - small[0] + 0.5).any()
    # a field built over the sequence's bounds loads the grown one
    field = SceneField(_cfg(True).field, torch.as_tensor(Sequence(boxed).bounds).float())
    field.load_state_dict(state)
    assert torch.equal(field.bounds, grown)
    mesh = mesh_run(tmp_path / "run")
    assert mesh.faces > 0


@pytest.mark.parametrize("stop", [3, 7])  # before the growth at frame 5, after it
def test_a_run_that_grew_resumes_bit_for_bit(boxed: Path, tmp_path: Path, stop: int) -> None:
    whole = run_job(SlamJob(boxed, tmp_path / "whole", _cfg(True), "slam"))
    part = tmp_path / "part"
    first = run_job(SlamJob(boxed, part, _cfg(True), "slam", stop_after=stop))
    assert not first.finished
    assert run_job(SlamJob(boxed, part, _cfg(True), "slam")).finished and whole.finished
    assert (part / "poses.tum").read_bytes() == (tmp_path / "whole" / "poses.tum").read_bytes()
    a, b = (torch.load(p / "field.pt", weights_only=True) for p in (part, tmp_path / "whole"))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_without_growing_the_run_says_where_the_view_left(boxed: Path, tmp_path: Path,
                                                         caplog: pytest.LogCaptureFixture
                                                         ) -> None:
    run_job(SlamJob(boxed, tmp_path / "run", _cfg(False), "slam"))
    lines = [r.message for r in caplog.records if "outside the field's bounds" in r.message]
    assert len(lines) == 1 and lines[0].startswith("frame ") and "--bounds" in lines[0]
    state = torch.load(tmp_path / "run" / "field.pt", weights_only=True)
    bounds = state_bounds(state)
    assert bounds is not None
    np.testing.assert_allclose(bounds.numpy(), [[-6, -1, -0.25], [-2.5, 3, 3]], atol=1e-6)
