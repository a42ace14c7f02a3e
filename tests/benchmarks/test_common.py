"""benchmarks/common.py: the paths every benchmark shares, sequences prepared on the fly,
timing and tables."""

from __future__ import annotations

from pathlib import Path

from benchmarks import common


def test_the_paths_are_the_checkouts() -> None:
    assert (common.ROOT / "pyproject.toml").is_file()
    assert common.SAMPLE == common.ROOT / "sample_data"
    assert common.DATA == common.ROOT.parent / "shared" / "data"
    assert common.BENCH_OUT.parent == common.ROOT


def test_a_prepared_sequence_is_used_as_it_is(tiny_sequence: Path) -> None:
    assert common.prepared_sequence(tiny_sequence) == tiny_sequence


def test_prepared_sequences_are_named_by_what_made_them() -> None:
    a = common._tag("synthetic", 40, "320x240", True, "warehouse", 0, None)
    assert a == "synthetic_40_320x240_warehouse_noise_seed0"
    assert common._tag("tum", None, None, True, "warehouse", 0, None) == "tum_fr1_rpy_150_None_None"
    assert common._tag("office0_mesh.ply", 250, "320x181", True, "x", 0,
                       Path("traj.txt")).endswith("_traj")


def test_tables_and_numbers() -> None:
    assert common.markdown_table(["a", "b"], [["x", "1"]], [False, True]) == \
        "| a | b |\n|---|---:|\n| x | 1 |"
    assert common.text_table([("a", 4), ("b", 4)], [["x", "1"]]).splitlines()[-1] == "x      1"
    assert (common.cm(0.0123), common.cm(None), common.cm(float("nan"))) == ("1.23", "-", "-")
    with common.stopwatch() as watch:
        sum(range(1000))
    assert watch.wall_s >= 0 and watch.cpu_s >= 0


def test_every_benchmark_imports_as_a_module_of_the_package() -> None:
    import importlib

    for path in sorted((common.ROOT / "benchmarks").glob("*.py")):
        module = importlib.import_module(f"benchmarks.{path.stem}")
        assert path.stem == "__init__" or callable(getattr(module, "main", None)) or \
            path.stem in ("common",), path.name
