"""`slam sweep` as the thesis' study instrument: explicit variant lists (each with its own
width, depth and seeds), a preset's own width kept unless given, a sweep folder made with
other settings refused by key, a failing run recorded while the sweep goes on, and the
report of a partial sweep marking what is missing."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from slamcore.config import DecoderChoice
from slamcore.errors import ConfigError, RunFolderError
from slamcore.workflows.prepare.prepare import PrepareOptions, prepare
from slamcore.workflows.sweep import execute as sweep_exec
from slamcore.workflows.sweep.archive import RESULT_FILES, archive_sweep, restore_sweep
from slamcore.workflows.sweep.plan import SweepSpec, Variant, parse_variants, plan_sweep
from slamcore.workflows.sweep.sweep import report_sweep, run_sweep, sweep_results

FAST = dict(preset="tiny", seeds=1, eval_points=2000, eval_views=4, workers=1,
            overrides=("mesh.voxel_size=0.15", "system.threads=1", "eval.cull=none"))


def _spec(seq: Path, out: Path, variants: str, **kw) -> SweepSpec:  # type: ignore[no-untyped-def]
    return SweepSpec(seq, out, variants=parse_variants(variants),
                     **{**FAST, **kw})  # type: ignore[arg-type]


def test_parse_variants() -> None:
    assert parse_variants("relu:s3, swish-selu-mish-alt,swish-selu-mish:h64:l6:ch16:cl3") == (
        Variant(DecoderChoice("relu"), seeds=3), Variant(DecoderChoice("swish-selu-mish-alt")),
        Variant(DecoderChoice("swish-selu-mish", hidden=64, layers=6, color_hidden=16,
                              color_layers=3)))


@pytest.mark.parametrize("text, message", [
    ("relu,swishy", r"unknown decoder 'swishy' \(valid: relu, swish-selu-mish, "
                    r"swish-selu-mish-2, swish-selu-mish-alt, thesis, thesis-alt, sigmoid"),
    ("relu:x3", r"'x3' in 'relu:x3' is not one of hN \(hidden\), lN \(layers\)"),
    ("relu:h", r"'h' in 'relu:h' is not one of"),
    ("relu:s0", "seeds of 'relu' must be positive, got 0"),
    (" , ", "--variants is empty"),
])
def test_bad_variants_are_clear_errors(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_variants(text)


def test_variant_plan_keeps_each_presets_width(tiny_sequence: Path, tmp_path: Path) -> None:
    spec = _spec(tiny_sequence, tmp_path, "relu:s3,swish-selu-mish-alt,swish-selu-mish:h64:l6,"
                 "mish:ch16:cl3", seeds=2)
    runs = plan_sweep(spec, threads=1)
    assert [r.name for r in runs] == [
        "relu-h32-s0", "relu-h32-s1", "relu-h32-s2",  # its own 3 seeds, first
        "swish-selu-mish-alt-h128-s0", "swish-selu-mish-alt-h128-s1",  # the sweep's --seeds
        "swish-selu-mish-h64-l6-s0", "swish-selu-mish-h64-l6-s1",
        "mish-h32-ch16-cl3-s0", "mish-h32-ch16-cl3-s1"]
    alt, wide, colour = (runs[i].cfg.field.decoder for i in (3, 5, 7))
    # the tiny preset's own decoder is 16 wide: the -alt preset's 128 wins without --hidden
    assert (alt.sdf_hidden, alt.color_hidden, alt.sdf_layers, alt.color_layers) == (128, 128, 5, 3)
    assert (wide.sdf_hidden, wide.sdf_layers, wide.color_layers, wide.activation) == (
        64, 6, 6, "swish-selu-mish")
    assert (colour.sdf_hidden, colour.color_hidden, colour.sdf_layers, colour.color_layers) == (
        32, 16, 2, 3)
    assert [r.cfg.system.seed for r in runs[:3]] == [0, 1, 2]


def test_grid_takes_the_colour_flags(tiny_sequence: Path, tmp_path: Path) -> None:
    spec = SweepSpec(tiny_sequence, tmp_path, ("swish-selu-mish-alt",), color_hidden=64,
                     color_layers=2, **FAST)  # type: ignore[arg-type]
    (run,) = plan_sweep(spec, threads=1)
    d = run.cfg.field.decoder
    assert run.name == "swish-selu-mish-alt-h128-ch64-cl2-s0"
    assert (d.sdf_hidden, d.sdf_layers, d.color_hidden, d.color_layers) == (128, 5, 64, 2)
    with pytest.raises(ConfigError, match="--variants replaces --decoders"):
        plan_sweep(replace(spec, variants=(Variant(DecoderChoice("relu")),)), threads=1)
    with pytest.raises(ConfigError, match="--color-layers must be positive"):
        plan_sweep(replace(spec, color_layers=0), threads=1)


@pytest.fixture(scope="module")
def failing(tiny_sequence: Path, tmp_path_factory: pytest.TempPathFactory):  # type: ignore
    """A two-variant sweep whose second run raises inside `run_job`: the first finishes."""
    out = tmp_path_factory.mktemp("study")
    spec = _spec(tiny_sequence, out, "relu,mish")
    real = sweep_exec.run_job

    def run_job(job):  # type: ignore[no-untyped-def]
        if job.cfg.field.decoder.activation == "mish":
            raise RuntimeError("simulated crash in frame 3")
        return real(job)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sweep_exec, "run_job", run_job)
        result = run_sweep(spec)
    return spec, result


@pytest.mark.slow
def test_a_failing_run_is_recorded_and_the_sweep_goes_on(failing) -> None:  # type: ignore
    spec, result = failing
    out = Path(spec.out)
    runs = {r["name"]: r for r in json.loads((out / "sweep.json").read_text())["runs"]}
    assert runs["relu-h32-s0"]["status"] == "done"
    assert (out / "relu-h32-s0" / "metrics.json").is_file()
    assert runs["mish-h32-s0"]["status"] == "failed"
    assert runs["mish-h32-s0"]["error"] == "RuntimeError: simulated crash in frame 3"
    assert [e.name for e in result.failed] == ["mish-h32-s0"]
    text = (out / "report.md").read_text()
    assert "- mish-h32-s0: failed: RuntimeError: simulated crash in frame 3" in text
    mish = result.report.rows[1]
    assert mish.seeds == () and mish.missing == ((0, "failed"),)


def test_report_of_a_partial_sweep_marks_what_is_missing(failing) -> None:  # type: ignore
    spec, _ = failing
    more = replace(spec, variants=(Variant(DecoderChoice("relu"), seeds=2),
                                   Variant(DecoderChoice("mish"))))
    report = report_sweep(more)  # runs nothing
    out = Path(spec.out)
    assert not (out / "relu-h32-s1").exists()
    relu, mish = report.rows
    assert relu.seeds == (0,) and relu.expected == 2 and relu.missing == ((1, "not run"),)
    assert mish.missing == ((0, "failed"),)
    acc = report.table.splitlines()[2]
    assert acc.startswith("| relu-h32 | relu | 32 | 2 | 1/2 | ") and acc.count(" n=1/2") == 7
    assert acc.endswith("| s1 not run |")
    assert [(r.name, r.missing) for r in sweep_results(more)] == [
        ("relu-h32-s0", ""), ("relu-h32-s1", "not run"), ("mish-h32-s0", "failed")]


@pytest.mark.slow
def test_sweep_folder_with_other_settings_is_refused_by_key(failing) -> None:  # type: ignore
    spec, _ = failing
    # no run folder of this variant exists: sweep.json's recorded settings refuse it
    other = replace(spec, variants=(Variant(DecoderChoice("tanh")),), eval_points=3000,
                    overrides=(*spec.overrides, "mapping.iterations=7"))
    with pytest.raises(ConfigError, match=r"other settings: eval.samples, "
                                          r"mapping.iterations differ"):
        run_sweep(other)
    assert not (Path(spec.out) / "tanh-h32-s0").exists()
    with pytest.raises(ConfigError, match="mapping.iterations"):
        report_sweep(other)
    # system.threads may change between a sweep and its resume
    same = replace(spec, variants=(Variant(DecoderChoice("relu")),),
                   overrides=(*spec.overrides[:-2], "system.threads=2", spec.overrides[-1]))
    assert not run_sweep(same).failed


def test_sweep_folder_of_another_sequence_is_refused(failing, tmp_path: Path) -> None:  # type: ignore
    spec, _ = failing
    other = prepare("synthetic", tmp_path / "seq", options=PrepareOptions(
        frames="4", resize="80x60", scene="warehouse", seed=1)).sequence_dir
    with pytest.raises(RunFolderError, match="made from another sequence"):
        run_sweep(replace(spec, sequence=other, variants=(Variant(DecoderChoice("tanh")),)))


def test_an_archived_study_resumes_elsewhere_without_rerunning(failing, tmp_path: Path
                                                               ) -> None:  # type: ignore
    spec, _ = failing
    archive = archive_sweep(Path(spec.out), tmp_path / "archive")
    assert archive.runs == ("relu-h32-s0",)  # the failed mish run is not archived
    kept = sorted(p.name for p in (tmp_path / "archive" / "relu-h32-s0").iterdir())
    assert kept == sorted(RESULT_FILES)  # no field, checkpoint or mesh
    moved = replace(spec, out=tmp_path / "elsewhere", variants=(Variant(DecoderChoice("relu")),))
    assert restore_sweep(tmp_path / "archive", Path(moved.out)).runs == ("relu-h32-s0",)

    def must_not_run(job):  # type: ignore[no-untyped-def]
        raise AssertionError(f"{job.out} was run again")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sweep_exec, "run_job", must_not_run)
        assert not run_sweep(moved).failed
    before = {r.name: r.headline for r in sweep_results(replace(spec, variants=moved.variants))}
    assert {r.name: r.headline for r in sweep_results(moved)} == before
    assert before["relu-h32-s0"] is not None
    # a run already in the target folder is never overwritten by the archive
    assert restore_sweep(tmp_path / "archive", Path(moved.out)).skipped == ("relu-h32-s0",)


def test_a_sweep_made_before_the_save_interval_settings_existed_still_resumes(
        failing, tmp_path: Path) -> None:  # type: ignore
    spec, _ = failing
    import shutil

    old = tmp_path / "old"
    shutil.copytree(spec.out, old)
    for path, section in ((old / "sweep.json", "settings"),
                          (old / "relu-h32-s0" / "manifest.json", "config")):
        data = json.loads(path.read_text())
        for key in ("checkpoint_every", "refine_checkpoint_s"):
            del data[section]["system"][key]
        path.write_text(json.dumps(data))
    moved = replace(spec, out=old, variants=(Variant(DecoderChoice("relu")),))
    assert [r.name for r in sweep_results(moved) if r.headline is not None] == ["relu-h32-s0"]
    other = replace(moved, overrides=(*spec.overrides, "mapping.iterations=7"))
    with pytest.raises(ConfigError, match="mapping.iterations"):
        report_sweep(other)
