"""`slam sweep` as a library: the grid, the report's statistics, a killed sweep's resume, the
same files from the inline, process-pool and Ray backends, and clear errors on bad input."""

from __future__ import annotations

import csv
import importlib.util
import json
import math
from dataclasses import replace
from pathlib import Path

import pytest

from slamcore.errors import ConfigError
from slamcore.eval.report import Headline, read_headline
from slamcore.workflows.run.slam import SlamJob, run_job
from slamcore.workflows.sweep.plan import SweepSpec, parse_ints, plan_sweep, threads_per_worker
from slamcore.workflows.sweep.report import (
    REPORT_COLUMNS,
    RunResult,
    aggregate,
    best_indices,
    markdown_report_table,
    mean_std,
    percent_change,
)
from slamcore.workflows.sweep.sweep import run_sweep

DECODERS = ("relu", "mish", "swish-selu-mish")
# one thread per run: results bit-identical whichever backend or resume produced them;
# no culling and a coarse mesh keep evaluation to about a second per run
FAST = dict(preset="tiny", hidden=(16,), seeds=1, eval_points=2000, eval_views=4, workers=1,
            overrides=("mesh.voxel_size=0.15", "system.threads=1", "eval.cull=none"))


def _spec(seq: Path, out: Path, decoders: tuple[str, ...], **kw) -> SweepSpec:  # type: ignore
    return SweepSpec(seq, out, decoders, **{**FAST, **kw})  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def resumed(tiny_sequence: Path, tmp_path_factory: pytest.TempPathFactory):  # type: ignore
    """Two decoders swept to the end by two worker processes; the third's run killed after 6
    of 12 frames; then the full three-decoder sweep in the same folder (in this process)."""
    out = tmp_path_factory.mktemp("sweep")
    run_sweep(_spec(tiny_sequence, out, DECODERS[:2], workers=2))
    mtimes = {n: (out / n / "metrics.json").stat().st_mtime_ns
              for n in ("relu-h16-s0", "mish-h16-s0")}
    third = plan_sweep(_spec(tiny_sequence, out, DECODERS), threads=1)[2]
    partial = run_job(SlamJob(tiny_sequence, third.run_dir, third.cfg, "slam", stop_after=6))
    assert not partial.finished
    events: list = []
    result = run_sweep(_spec(tiny_sequence, out, DECODERS), events.append)
    return out, mtimes, result, events


@pytest.mark.slow
def test_sweep_writes_the_table_and_charts(resumed) -> None:  # type: ignore[no-untyped-def]
    out, _, result, _ = resumed
    assert [r.variant for r in result.report.rows] == ["relu-h16", "mish-h16",
                                                       "swish-selu-mish-h16"]
    for name in ("report.md", "report.csv", "compare_bars.png", "compare_normalised.png",
                 "sweep.json"):
        assert out / name in result.written, name
    for png in ("compare_bars.png", "compare_normalised.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (out / "report.md").read_text()
    assert "| swish-selu-mish-h16 | swish-selu-mish | 16 | 4 | 1 |" in text and "**" in text
    rows = list(csv.DictReader((out / "report.csv").open()))
    relu = read_headline(out / "relu-h16-s0" / "metrics.json")
    mish = read_headline(out / "mish-h16-s0" / "metrics.json")
    assert float(rows[1]["ate_rmse_m_mean"]) == mish.ate_rmse_m
    expected = 100 * (mish.accuracy_m - relu.accuracy_m) / relu.accuracy_m  # type: ignore
    assert float(rows[1]["accuracy_m_vs_baseline_pct"]) == pytest.approx(expected)
    assert rows[0]["accuracy_m_vs_baseline_pct"] == ""  # the baseline itself


@pytest.mark.slow
def test_killed_sweep_resumes_without_redoing_finished_runs(resumed) -> None:  # type: ignore
    out, mtimes, _result, events = resumed
    for name, mtime in mtimes.items():
        assert (out / name / "metrics.json").stat().st_mtime_ns == mtime, name
    status = {r["name"]: (r["status"], r["stages"]) for r in
              json.loads((out / "sweep.json").read_text())["runs"]}
    assert status == {"relu-h16-s0": ("skipped", []), "mish-h16-s0": ("skipped", []),
                      "swish-selu-mish-h16-s0": ("done", ["run", "mesh", "eval"])}
    manifest = json.loads((out / "swish-selu-mish-h16-s0" / "manifest.json").read_text())
    assert manifest["progress"]["finished"] and manifest["progress"]["frames_done"] == 12
    assert manifest["device"].startswith("cpu") and manifest["package_version"]
    assert manifest["config"]["field"]["decoder"]["activation"] == "swish-selu-mish"
    assert [(e.done, e.total) for e in events] == [(2, 3), (3, 3)]


def _same_files(a: Path, b: Path) -> None:
    assert (a / "poses.tum").read_bytes() == (b / "poses.tum").read_bytes()
    assert (a / "mesh.ply").read_bytes() == (b / "mesh.ply").read_bytes()
    ha, hb = read_headline(a / "metrics.json"), read_headline(b / "metrics.json")
    timing = dict(duration_s=None, fps=None)
    assert replace(ha, **timing) == replace(hb, **timing)


@pytest.mark.slow
def test_inline_gives_the_same_files_as_the_pool_and_the_resume(  # type: ignore
        resumed, tiny_sequence: Path, tmp_path: Path) -> None:
    out = resumed[0]
    result = run_sweep(_spec(tiny_sequence, tmp_path, ("mish", "swish-selu-mish")))
    assert not result.failed
    # mish ran in a worker process above; swish-selu-mish was killed and resumed
    for name in ("mish-h16-s0", "swish-selu-mish-h16-s0"):
        _same_files(out / name, tmp_path / name)


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                    reason="Ray is not installed (the optional extra `ray`: pip install slam[ray])")
def test_ray_backend_gives_the_same_files(resumed, tiny_sequence: Path,  # type: ignore
                                          tmp_path: Path) -> None:
    result = run_sweep(_spec(tiny_sequence, tmp_path, ("relu",), backend="ray"))
    assert not result.failed, result.failed
    _same_files(resumed[0] / "relu-h16-s0", tmp_path / "relu-h16-s0")


@pytest.mark.slow
def test_resume_with_other_settings_is_refused(resumed, tiny_sequence: Path  # type: ignore
                                               ) -> None:
    out = resumed[0]
    spec = _spec(tiny_sequence, out, DECODERS)
    spec = replace(spec, overrides=(*spec.overrides, "mapping.iterations=7"))
    with pytest.raises(ConfigError, match="mapping.iterations"):
        run_sweep(spec)


def test_grid_names_and_configs(tiny_sequence: Path, tmp_path: Path) -> None:
    spec = _spec(tiny_sequence, tmp_path, ("relu", "swish-selu-mish-alt"), hidden=(32, 64),
                 layers=(3,), seeds=2)
    runs = plan_sweep(spec, threads=4)
    assert [r.name for r in runs][:3] == ["relu-h32-l3-s0", "relu-h32-l3-s1", "relu-h64-l3-s0"]
    assert len(runs) == 8 and len({r.run_dir for r in runs}) == 8
    last = runs[-1]
    assert last.name == "swish-selu-mish-alt-h64-l3-s1" and last.cfg.system.seed == 1
    d = last.cfg.field.decoder
    assert (d.sdf_hidden, d.color_hidden, d.sdf_layers, d.color_layers) == (64, 64, 3, 3)
    assert last.cfg.system.threads == 1  # the --set override wins over the worker's share
    default = plan_sweep(replace(spec, hidden=(), layers=(), overrides=()), threads=4)
    assert default[-1].name == "swish-selu-mish-alt-h128-s1"
    assert default[-1].cfg.system.threads == 4 and default[-1].cfg.eval.samples == 2000
    assert threads_per_worker(16, 3) == 5 and threads_per_worker(2, 4) == 1


@pytest.mark.parametrize("change, message", [
    (dict(decoders=("relu", "foo")), r"unknown decoder 'foo' \(valid: relu, swish-selu-mish"),
    (dict(decoders=()), r"--decoders is empty.*valid: relu"),
    (dict(hidden=(32, 0)), "--hidden must be positive, got 0"),
    (dict(layers=(-1,)), "--layers must be positive"),
    (dict(seeds=0), "--seeds must be positive"),
    (dict(backend="spark"), r"unknown backend 'spark' \(valid: local, ray\)"),
])
def test_bad_grid_is_a_clear_error(tiny_sequence: Path, tmp_path: Path, change,  # type: ignore
                                   message) -> None:
    with pytest.raises(ConfigError, match=message):
        run_sweep(replace(_spec(tiny_sequence, tmp_path / "s", DECODERS), **change))
    assert not (tmp_path / "s").exists()


def test_parse_ints() -> None:
    assert parse_ints("32, 64,32", "--hidden") == (32, 64)
    assert parse_ints(None, "--hidden") == ()
    with pytest.raises(ConfigError, match="'x' is not an integer"):
        parse_ints("32,x", "--hidden")


def test_mean_std_and_percent_change() -> None:
    assert mean_std([1.0, 2.0, 3.0]) == (2.0, 1.0, 3)  # sample deviation (ddof 1)
    assert mean_std([4.0, None, math.nan]) == (4.0, None, 1)
    assert mean_std([None]) == (None, None, 0)
    assert percent_change(1.5, 2.0) == -25.0
    assert percent_change(1.0, 0.0) is None and percent_change(None, 1.0) is None


def _result(variant: str, seed: int, acc: float, ratio: float) -> RunResult:
    decoder = variant.split("-h")[0]
    return RunResult(f"{variant}-s{seed}", variant, "relu-h32", decoder, 32, "2", seed,
                     Headline(accuracy_m=acc, completion_ratio=ratio))


def test_aggregate_baseline_and_best() -> None:
    results = [_result("relu-h32", 0, 0.02, 80.0), _result("relu-h32", 1, 0.04, 90.0),
               _result("mish-h32", 0, 0.015, 70.0), _result("mish-h32", 1, 0.015, 80.0),
               RunResult("tanh-h32-s0", "tanh-h32", "relu-h32", "tanh", 32, "2", 0, None)]
    rows = aggregate(results)
    acc = [c[0] for c in REPORT_COLUMNS].index("accuracy_m")
    ratio = [c[0] for c in REPORT_COLUMNS].index("completion_ratio")
    relu, mish, tanh = rows
    assert relu.stats[acc].mean == pytest.approx(0.03) and relu.stats[acc].vs_baseline_pct is None
    assert relu.stats[acc].std == pytest.approx(math.sqrt(2) * 0.01)
    assert mish.stats[acc].vs_baseline_pct == pytest.approx(-50.0)
    assert mish.stats[ratio].vs_baseline_pct == pytest.approx(100 * (75 - 85) / 85)
    assert tanh.seeds == () and tanh.stats[acc].mean is None
    best = best_indices(rows)
    assert best[acc] == {1} and best[ratio] == {0}  # lower accuracy, higher ratio is better
    assert best_indices(aggregate(results[:1] + [replace(results[2], headline=Headline(
        accuracy_m=0.02))]))[acc] == {0, 1}  # ties: both are the best
    # the thesis' convention: +50 % is better (lower error); Welch's t with one sample
    # without spread: t = 0.015 / 0.01 = 1.5 on 1 degree of freedom (a Cauchy law), so
    # p = 1 - 2 atan(1.5) / pi
    assert mish.stats[acc].improvement_pct == pytest.approx(50.0)
    assert mish.stats[acc].p_value == pytest.approx(1 - 2 * math.atan(1.5) / math.pi)
    assert mish.stats[ratio].improvement_pct == pytest.approx(100 * (75 - 85) / 85)
    table = markdown_report_table(rows)
    assert ("| relu-h32 | relu | 32 | 2 | 2 | 3.000 ± 1.414 | - | **85.000 ± 7.071** | "
            "**15.000 ± 7.071** |") in table
    assert "| mish-h32 | mish | 32 | 2 | 2 | **1.500 ± 0.000 (+50.0%, p=0.37)** |" in table
    # variation ratio = 100 - completion ratio: 25 against 15, lower is better; equal
    # spreads: t = 10 / 7.071 = sqrt(2) on 2 degrees of freedom, p = 1 - t / sqrt(2 + t^2)
    assert mish.stats[ratio].p_value == pytest.approx(1 - math.sqrt(2) / 2)
    assert "| 75.000 ± 7.071 (-11.8%, p=0.29) | 25.000 ± 7.071 (-66.7%, p=0.29) |" in table
    assert table.splitlines()[-1].endswith("| 0/1 | - | - | - | - | - | - | - | s0 not run |")
