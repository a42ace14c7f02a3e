"""The decoder choice (one dataclass for --decoder/--hidden/--layers/--color-*) and the one
function that names run folders after it, in both layouts (slamcore/config/choice.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from slamcore.config import DecoderChoice, SlamConfig, build_config, run_label
from slamcore.config.sections import DecoderConfig
from slamcore.errors import ConfigError
from slamcore.workflows.sweep.plan import SweepRun

ARCHIVE = Path(__file__).resolve().parents[2] / "benchmarks" / "results" / "thesis-0_250_2-cpu"


def _cfg(preset: str, choice: DecoderChoice) -> SlamConfig:
    return build_config(preset, decoder=choice)


@pytest.mark.parametrize(("preset", "choice", "name"), [
    ("tiny", DecoderChoice(), "tiny-relu"),
    ("quick", DecoderChoice("swish-selu-mish"), "quick-swish-selu-mish"),
    ("quick", DecoderChoice("relu", hidden=64), "quick-relu-h64"),
    ("quick", DecoderChoice("relu", hidden=32), "quick-relu"),  # the variant's own width
    ("quick", DecoderChoice("relu", layers=3, color_hidden=16), "quick-relu-h32x16-l3"),
    ("replica", DecoderChoice("swish-selu-mish-alt"), "replica-swish-selu-mish-alt"),
    ("tiny", DecoderChoice(layers=3), "tiny-relu-h32-l3"),  # the variant's width, not tiny's
])
def test_the_run_layout(preset: str, choice: DecoderChoice, name: str) -> None:
    cfg = _cfg(preset, choice)
    assert run_label(cfg.field.decoder, preset=cfg.preset) == name


@pytest.mark.parametrize(("choice", "name"), [
    (DecoderChoice("relu"), "relu-h32-s0"),
    (DecoderChoice("relu", hidden=32), "relu-h32-s0"),
    (DecoderChoice("relu", layers=2), "relu-h32-l2-s0"),  # explicit depth: named
    (DecoderChoice("swish-selu-mish-alt"), "swish-selu-mish-alt-h128-s0"),
    (DecoderChoice("swish-selu-mish", 64, 6, 16, 3), "swish-selu-mish-h64-l6-ch16-cl3-s0"),
])
def test_the_sweep_layout(choice: DecoderChoice, name: str) -> None:
    run = SweepRun(choice, 0, _cfg("replica", choice), Path())
    assert run.name == name and run.variant == name.removesuffix("-s0")
    assert run.label("relu").startswith("relu-h")


def test_the_archived_sweeps_folders_keep_their_names() -> None:
    """A sweep resumes by its run folders' names: the archive's must come out the same."""
    if not (ARCHIVE / "sweep.json").is_file():
        pytest.skip(f"{ARCHIVE} is not present")
    runs = json.loads((ARCHIVE / "sweep.json").read_text())["runs"]
    assert runs
    for r in runs:
        choice = DecoderChoice(r["decoder"], r["hidden"], r["layers"])
        run = SweepRun(choice, r["seed"], _cfg("replica", choice), Path())
        assert run.name == r["name"] and (ARCHIVE / run.name).is_dir()


def test_a_choice_is_checked_and_resolved_on_the_presets_decoder() -> None:
    assert not DecoderChoice().given and DecoderChoice(layers=3).given
    with pytest.raises(ConfigError, match="unknown decoder 'nope'"):
        DecoderChoice("nope").check()
    with pytest.raises(ConfigError, match="decoder --color-layers must be positive"):
        DecoderChoice("relu", color_layers=0).check()
    tiny = DecoderConfig(geo_features=7, sdf_hidden=16, color_hidden=16)
    d = DecoderChoice(color_layers=1).resolve(tiny)
    assert (d.name, d.sdf_hidden, d.color_layers, d.geo_features) == ("relu", 32, 1, 7)
