"""benchmarks/thesis_tables.py: the study's plan, the thesis' own column read from the
reference file, Welch's p-value and the detectable difference, and the table from metrics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from benchmarks import thesis_tables as tt


def _args(tmp_path: Path, *extra: str):  # type: ignore[no-untyped-def]
    return tt._args(["--work", str(tmp_path), *extra])


def test_the_plan_interleaves_seeds_so_a_partial_study_stays_balanced(tmp_path: Path) -> None:
    runs = tt.plan(_args(tmp_path, "--seeds", "3"))
    assert [(r.variant, r.seed) for r in runs] == [
        ("relu", 0), ("thesis", 0), ("relu", 1), ("thesis", 1), ("relu", 2), ("thesis", 2)]
    assert runs[3].path == tmp_path / "runs" / "thesis-s1"


def test_the_thesis_column_comes_from_the_reference_file() -> None:
    if not tt.THESIS_NUMBERS.is_file():
        pytest.skip(f"{tt.THESIS_NUMBERS} is not present")
    table = tt.thesis_table(tt.THESIS_NUMBERS)
    for label, _key, _scale, _lower in tt.ROWS:
        row = table[label]  # every row the study prints has the thesis' figures
        float(row["Our Method"]), float(row["Co-SLAM"])
        assert row["V/S Co-SLAM %"]  # the first such column: Our Method's


def test_a_table_7_1_file_is_parsed_by_its_columns(tmp_path: Path) -> None:
    ref = tmp_path / "ref.md"
    ref.write_text("## Table 7.1 (x)\n\n| metric | Our Method | V/S Co-SLAM % | Alt | V/S Co-SLAM "
                   "% | Co-SLAM |\n|---|---:|---:|---:|---:|---:|\n| Accuracy (cm, lower better) "
                   "| 2.5 | 1.0 | 2.7 | 0.5 | 2.8 |\n\n## Table 7.2\n| a | b |\n")
    table = tt.thesis_table(ref)
    assert table["Accuracy (cm, lower better)"] == {"Our Method": "2.5", "V/S Co-SLAM %": "1.0",
                                                    "Alt": "2.7", "Co-SLAM": "2.8"}


def test_welch_and_the_detectable_difference() -> None:
    from scipy import stats

    a, b = [1.0, 1.2, 1.1, 0.9], [1.5, 1.4, 1.7, 1.6]
    p, mdd = tt.welch(a, b)
    assert p == pytest.approx(stats.ttest_ind(a, b, equal_var=False).pvalue)
    se = np.sqrt(np.var(a, ddof=1) / 4 + np.var(b, ddof=1) / 4)  # equal variances: df = 6
    assert mdd == pytest.approx((stats.t.ppf(0.975, 6) + stats.t.ppf(0.8, 6)) * se)
    assert tt.welch([1.0], b) == (None, None)


def test_the_table_sets_the_seeds_beside_the_thesis(tmp_path: Path) -> None:
    args = _args(tmp_path, "--seeds", "2")
    for k, run in enumerate(tt.plan(args)):
        run.path.mkdir(parents=True)
        acc = 0.020 + (0.002 if run.variant == "thesis" else 0.0) + 0.0005 * run.seed
        (run.path / "metrics.json").write_text(json.dumps(
            {"accuracy_m": acc, "completion_m": 0.03, "completion_ratio": 90.0 + k,
             "accuracy_floor_m": 0.011}))
    text = tt.table_markdown(args, tt.plan(args), "cmd")
    row = next(line for line in text.splitlines() if line.startswith("| Accuracy (cm"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2] == "2.0250 ± 0.0354" and cells[4] == "2.2250 ± 0.0354"
    assert cells[5] == "+0.2000"
    assert "1.1000 cm at 200,000 samples" in text
    depth = next(line for line in text.splitlines() if line.startswith("| Depth L1"))
    assert "not run" in depth  # no Depth L1 in these metrics: said, never averaged away


def test_a_recorded_run_is_skipped_and_its_record_feeds_the_table(tmp_path: Path) -> None:
    args = _args(tmp_path / "work", "--seeds", "1", "--variants", "relu",
                 "--record", str(tmp_path / "records"))
    run = tt.plan(args)[0]
    assert run.record == tmp_path / "records" / "relu-s0.json"
    run.path.mkdir(parents=True)
    (run.path / "metrics.json").write_text(json.dumps({"accuracy_m": 0.015}))
    tt.record(run, 12.0)
    for file in run.path.iterdir():  # the work folder is gone, as in a new session
        file.unlink()
    body = json.loads(run.record.read_text())
    assert body["run_seconds"] == 12.0 and body["variant"] == "relu" and body["commit"]
    assert tt._metric(run, "metrics.json", "accuracy_m") == 0.015
    assert tt.run_one(run, tmp_path / "no-sequence", args) is None  # recorded: not run again
    assert not (run.path / "mesh.ply").exists()


def test_a_record_is_not_rewritten_by_a_later_stage(tmp_path: Path) -> None:
    args = _args(tmp_path / "work", "--seeds", "1", "--variants", "relu",
                 "--record", str(tmp_path / "records"))
    run = tt.plan(args)[0]
    run.path.mkdir(parents=True)
    (run.path / "metrics.json").write_text(json.dumps({"accuracy_m": 0.015}))
    tt.record(run, 12.0)
    (run.path / "metrics.json").write_text(json.dumps({"accuracy_m": 0.020}))
    tt.record(run, None)  # --stage eval, or a restarted study, passing by a recorded run
    assert run.record is not None
    body = json.loads(run.record.read_text())
    assert body["run_seconds"] == 12.0 and body["metrics.json"]["accuracy_m"] == 0.015
