"""Help texts say what is true: every preset and decoder listed, real defaults shown, no
type placeholders on flags, and `slam --help` fast because it loads neither torch nor
Open3D (checked in a fresh interpreter)."""

from __future__ import annotations

import subprocess
import sys

import pytest
from typer.testing import CliRunner

from cli.app import app
from cli.prepare import KIND_NAMES
from slamcore.config import DECODER_PRESETS, PRESETS, EvalConfig, MeshConfig

runner = CliRunner()
COMMANDS = ("prepare", "run", "map", "track", "mesh", "demo", "eval", "sweep")

PROBE = """
import sys, time
start = time.process_time()
sys.argv = ["slam", *sys.argv[1:]]
from cli.app import main
try:
    main()
except SystemExit:
    pass
print("CPU", time.process_time() - start)
print("LOADED", *[m for m in ("torch", "open3d", "matplotlib", "scipy") if m in sys.modules])
"""


def _help(*args: str) -> str:
    result = runner.invoke(app, [*args, "--help"], terminal_width=400, max_content_width=400)
    assert result.exit_code == 0, result.output
    return " ".join(result.output.split())


@pytest.mark.slow
@pytest.mark.parametrize("args", [(), ("run",), ("eval",)])
def test_help_imports_neither_torch_nor_open3d(args: tuple[str, ...]) -> None:
    proc = subprocess.run([sys.executable, "-c", PROBE, *args, "--help"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = {head: tail for head, _, tail in (line.partition(" ")
             for line in proc.stdout.splitlines() if line.startswith(("CPU", "LOADED")))}
    assert lines["LOADED"].split() == [], lines["LOADED"]
    assert float(lines["CPU"]) < 1.0  # CPU time, so a busy machine does not make it flaky


@pytest.mark.parametrize("command", ["run", "map", "sweep"])
def test_every_preset_and_decoder_is_listed(command: str) -> None:
    text = _help(command)
    for name in PRESETS:
        assert name in text, name
    if command != "sweep":  # sweep lists its decoders in --decoders
        assert "relu" in text
    for name in DECODER_PRESETS:
        assert name in text, name


@pytest.mark.parametrize("command", COMMANDS)
def test_no_type_placeholders_on_flags_nor_braces(command: str) -> None:
    text = _help(command)
    assert "<bool>" not in text
    assert "{" not in text and "}" not in text


def test_help_shows_the_real_defaults() -> None:
    ev = _help("eval")
    d = EvalConfig()
    for flag, value in (("--points", d.samples), ("--views", d.n_views), ("--cull", d.cull),
                        ("--seed", d.seed)):
        after = ev.split(flag, 1)[1].split("--", 1)[0]
        assert f"[default: {value}]" in after, (flag, after)
    mesh = _help("mesh")
    assert f"mesh.voxel_size, {MeshConfig().voxel_size:g} unless set" in mesh
    assert f"mesh.cull, {MeshConfig().cull} unless set" in mesh
    sweep = _help("sweep").split("--workers", 1)[1].split("--backend", 1)[0]
    assert "half the cores" in sweep and "[default: 0]" not in sweep
    # literal help: bracketed text written into a help string stays visible
    assert "[default:" in _help("prepare")


def test_track_help_names_the_run_folder_option() -> None:
    text = _help("track")
    assert "-o" in text and "made by `slam map`" in text and "RUN given" not in text


def test_kind_names_match_the_workflow() -> None:
    from slamcore.workflows.prepare.prepare import KINDS

    assert tuple(KIND_NAMES) == tuple(KINDS)


def test_choices_in_help_come_from_the_config_types() -> None:
    from slamcore.config.checks import choices
    from slamcore.config.sections import CullMode, Device, Extraction, Protocol

    for command, flag, annotation, sep in (("run", "--device", Device, "|"),
                                           ("eval", "--protocol", Protocol, " | "),
                                           ("eval", "--cull", CullMode, " | "),
                                           ("mesh", "--cull", CullMode, "|"),
                                           ("mesh", "--extract", Extraction, " | ")):
        after = _help(command).split(flag, 1)[1]
        assert sep.join(choices(annotation)) in after.split(" --", 1)[0], (command, flag)


def test_every_command_is_a_module_level_function() -> None:
    import importlib

    for info in app.registered_commands:
        func = info.callback
        assert func is not None and "<locals>" not in func.__qualname__, func
        assert getattr(importlib.import_module(func.__module__), func.__name__) is func
