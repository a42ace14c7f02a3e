"""The fast lane stays fast: every test that starts a process (`slam`, a script, another
interpreter) or compiles a kernel is marked `slow` (`pytest -m "not slow"` leaves it out)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPAWNS = re.compile(r"\bsubprocess\.(run|Popen|check_output|call)\b")
HELPERS = ("tests.cli.slam_subprocess", "tests.cli.slam_forks")


def _unmarked_spawners(path: Path) -> list[str]:
    source = path.read_text()
    tree = ast.parse(source)
    helpers = {a.asname or a.name for node in tree.body if isinstance(node, ast.ImportFrom)
               and node.module in HELPERS for a in node.names if a.name[0].islower()}
    calls = re.compile(r"\b(" + "|".join(map(re.escape, helpers)) + r")\(") if helpers else None
    bad = []
    for fn in tree.body:
        if not isinstance(fn, ast.FunctionDef) or not fn.name.startswith("test"):
            continue
        marks = " ".join(ast.unparse(d) for d in fn.decorator_list)
        body = ast.get_source_segment(source, fn) or ""
        spawns = SPAWNS.search(body) or (calls and calls.search(body)) or "kernel_build" in marks
        if spawns and "mark.slow" not in marks:
            bad.append(f"{path.relative_to(ROOT)}::{fn.name}")
    return bad


def test_every_test_that_starts_a_process_is_marked_slow() -> None:
    bad = [b for p in sorted((ROOT / "tests").rglob("test_*.py")) for b in _unmarked_spawners(p)]
    assert not bad, bad
