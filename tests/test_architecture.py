"""The import rules of DESIGN.md section 1, read from the source with `ast`."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BASE = {"errors", "config", "utils"}

#: package -> the slamcore packages it may import (itself always allowed).
ALLOWED: dict[str, set[str]] = {
    "errors": set(),
    "config": {"errors"},
    "utils": {"errors", "config"},
    "geometry": BASE,
    "formats": BASE | {"geometry"},
    "data": BASE | {"geometry", "formats"},
    "field": BASE | {"geometry"},
    "render": BASE | {"geometry", "field"},
    "losses": BASE | {"geometry", "render"},
    "mesh": BASE | {"geometry"},
    "occupancy": BASE | {"geometry"},
    "eval": BASE | {"geometry", "formats", "mesh"},
    "slam": BASE | {"geometry", "formats", "data", "field", "render", "losses", "mesh",
             "occupancy"},
    "checkpoint": BASE | {"geometry", "formats", "data", "field", "render", "losses", "mesh",
                          "slam", "eval"},
    "workflows": BASE | {"geometry", "formats", "data", "field", "render", "losses", "mesh",
                         "slam", "eval", "checkpoint", "occupancy"},
}
CLI_ALLOWED = {"workflows", "config", "errors"}


def _module_name(path: Path) -> str:
    """The dotted module name of a file under ROOT ("slamcore.geometry.lie")."""
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _absolute(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    """The absolute module an `ImportFrom` names, relative ones (`from ..x import y`)
    resolved against the importing module."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def _dynamic(node: ast.Call) -> str | None:
    """The module named by `importlib.import_module("a.b")` or `__import__("a.b")`."""
    func = node.func
    name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
    if name in ("import_module", "__import__") and node.args and \
            isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
        return node.args[0].value
    return None


def _imports(path: Path, source: str | None = None) -> list[str]:
    """Every module `path` imports, as absolute dotted names: `import a.b`, `from a import b`
    (both `a` and `a.b`, so a module imported from its package counts), relative imports,
    and importlib / __import__ calls with a literal name."""
    tree = ast.parse(path.read_text() if source is None else source, filename=str(path))
    module, is_package = _module_name(path), path.name == "__init__.py"
    names: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _absolute(node, module, is_package)
            names.append(target)
            names += [f"{target}.{a.name}" for a in node.names if a.name != "*"]
        elif isinstance(node, ast.Call) and (dynamic := _dynamic(node)) is not None:
            names.append(dynamic)
    return names


def _package_of(path: Path) -> str:
    rel = path.relative_to(ROOT / "slamcore")
    return rel.parts[0].removesuffix(".py")


def _slamcore_targets(names: list[str]) -> set[str]:
    return {n.split(".")[1] for n in names if n.startswith("slamcore.") and n.count(".") >= 1}


LIB_FILES = sorted(p for p in (ROOT / "slamcore").rglob("*.py") if p.name != "__init__.py"
                   or p.parent != ROOT / "slamcore")


@pytest.mark.parametrize("path", LIB_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_slamcore_layering(path: Path) -> None:
    package = _package_of(path)
    names = _imports(path)
    assert not any(n == "cli" or n.startswith("cli.") for n in names), "slamcore imports cli"
    allowed = ALLOWED.get(package)
    assert allowed is not None, f"package slamcore.{package} is missing from the rule table"
    bad = _slamcore_targets(names) - allowed - {package, "__version__"}
    assert not bad, f"slamcore.{package} may not import {sorted(bad)}"


BENCH_FILES = sorted((ROOT / "benchmarks").glob("*.py"))
#: Benchmarks also run by path (`python benchmarks/NAME.py`): the pinned studies' command line
#: (thesis_tables) and issue 31's (live_camera).
BY_PATH = ("thesis_tables.py", "live_camera.py")


@pytest.mark.parametrize("path", BENCH_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_benchmarks_import_only_the_library_and_themselves(path: Path) -> None:
    names = _imports(path)
    bad = [n for n in names if n.split(".")[0] in ("cli", "tests")]
    assert not bad, f"{path.name} may import slamcore and benchmarks only, not {bad}"
    source = path.read_text()
    assert "spec_from_file_location" not in source, f"{path.name}: import benchmarks.NAME"
    if path.name not in BY_PATH:  # their guarded bootstrap: a spelling pinned elsewhere
        assert "sys.path" not in source, f"{path.name}: run as python -m benchmarks.NAME"


@pytest.mark.parametrize("path", [*LIB_FILES, *sorted((ROOT / "cli").rglob("*.py"))],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_the_library_and_the_cli_never_import_benchmarks(path: Path) -> None:
    assert not any(n.split(".")[0] == "benchmarks" for n in _imports(path)), path


def test_the_shared_data_path_is_spelled_once_in_the_benchmarks() -> None:
    spelled = [p.name for p in BENCH_FILES if '"shared"' in p.read_text()]
    assert spelled == ["common.py"], spelled


def test_config_does_not_import_torch() -> None:
    for path in (ROOT / "slamcore" / "config").rglob("*.py"):
        assert not any(n.split(".")[0] == "torch" for n in _imports(path)), path


@pytest.mark.parametrize("path", sorted((ROOT / "cli").rglob("*.py")),
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_cli_imports_only_the_front_packages(path: Path) -> None:
    bad = _slamcore_targets(_imports(path)) - CLI_ALLOWED
    assert not bad, f"{path.name} may import only slamcore.{sorted(CLI_ALLOWED)}, not {bad}"


def test_library_never_names_cuda_device() -> None:
    offenders = [p for p in LIB_FILES if p.parts[-2] != "workflows"
                 and ('"cuda"' in p.read_text() or "'cuda'" in p.read_text())]
    allowed = {ROOT / "slamcore" / "utils" / "runtime.py", ROOT / "slamcore" / "config" /
               "sections.py"}
    assert set(offenders) <= allowed, offenders


def test_rule_checker_catches_a_wrong_arrow() -> None:
    probe = ROOT / "slamcore" / "geometry" / "probe.py"
    source = "from slamcore.slam import tracker\nimport slamcore.workflows.run\n"
    assert _slamcore_targets(_imports(probe, source)) == {"slam", "workflows"}


@pytest.mark.parametrize("source", [
    "from ..workflows import slam\n",
    "from .. import workflows\n",
    "from slamcore import workflows\n",
    "import importlib\nm = importlib.import_module('slamcore.workflows.run.slam')\n",
    "from importlib import import_module\nm = import_module('slamcore.workflows')\n",
    "m = __import__('slamcore.workflows.run.slam')\n",
])
def test_a_probe_in_geometry_importing_workflows_fails_the_rules(source: str) -> None:
    probe = ROOT / "slamcore" / "geometry" / "probe.py"  # never written: parsed from `source`
    bad = _slamcore_targets(_imports(probe, source)) - ALLOWED["geometry"] - {"geometry"}
    assert bad == {"workflows"}


def test_relative_import_inside_a_package_resolves_to_that_package() -> None:
    probe = ROOT / "slamcore" / "geometry" / "probe.py"
    assert "slamcore.geometry.lie" in _imports(probe, "from .lie import so3_exp\n")
    init = ROOT / "slamcore" / "geometry" / "__init__.py"
    assert "slamcore.geometry.lie" in _imports(init, "from . import lie\n")
