"""Bad input, tried as a new user would, through `slam`'s entry point in a subprocess:
every case ends in one line naming what is wrong, exit code 1 (2 for usage), no traceback,
and a refused run leaves no run folder. The table of docs/errors.md "What bad input looks like"
lists these cases by id (test_the_docs_list_every_case keeps the two in step).

Each case is a fork of one process that has loaded `slam` (tests/cli/slam_forks.py), as
many at a time as there are CPUs: most of a refused command's cost is loading torch, once
here instead of once per case. test_a_fork_answers_as_the_executable_does runs some cases
through the installed executable too and compares."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from slamcore.checkpoint import Manifest, RunFolder
from slamcore.config import build_config, to_dict
from slamcore.data.sequence import Sequence
from tests.cli.slam_forks import Command, run_forked
from tests.cli.slam_subprocess import slam, user_env

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_data"


@dataclass(frozen=True)
class Case:
    """`setup(tmp)` prepares the input and returns the `slam` arguments."""

    id: str
    setup: Callable[[Path], list[str]]
    expect: str  # a substring of the one line the user sees
    code: int = 1
    no_output: str | None = None  # a path (relative to tmp) that must not be created


def _seq(tmp: Path, edit: Callable[[Path], object] | None = None) -> Path:
    """A copy of the bundled sample sequence with `edit` applied."""
    seq = tmp / "seq"
    shutil.copytree(SAMPLE, seq)
    if edit is not None:
        edit(seq)
    return seq


def _meta(change: Callable[[dict], object]) -> Callable[[Path], None]:
    def edit(seq: Path) -> None:
        data = json.loads((seq / "sequence.json").read_text())
        out = change(data)
        (seq / "sequence.json").write_text(json.dumps(data if out is None else out))
    return edit


def _run_cmd(edit: Callable[[Path], object] | None = None, *extra: str) -> Callable[[Path], list[str]]:
    return lambda tmp: ["run", str(_seq(tmp, edit)), "-o", str(tmp / "run"), "--preset", "tiny",
                        *extra]


def _folder_as_mesh(tmp: Path) -> list[str]:
    """`slam eval` given a folder where the mesh should be."""
    (tmp / "m").mkdir()
    return ["eval", str(tmp / "m"), "--gt", str(tmp / "m")]


def _sets(*items: str) -> Callable[[Path], list[str]]:
    args = [a for item in items for a in ("--set", item)]
    return lambda tmp: ["run", str(SAMPLE), "-o", str(tmp / "run"), "--preset", "tiny", *args]


def _run_folder(tmp: Path, manifest: object | None = None, files: dict[str, bytes] | None = None,
                ) -> Path:
    """A run folder as `slam run` starts it (manifest of the sample sequence), edited."""
    run = tmp / "run"
    run.mkdir()
    if manifest is None:
        seq = Sequence(SAMPLE)
        RunFolder(run).write_manifest(Manifest(str(SAMPLE), seq.fingerprint(),
                                               to_dict(build_config("tiny")), "slam"))
    else:
        (run / "manifest.json").write_text(manifest if isinstance(manifest, str)
                                           else json.dumps(manifest))
    for name, data in (files or {}).items():
        (run / name).write_bytes(data)
    return run


PLY_HEAD = ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
            "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
            "end_header\n")
PLY_BODY = "0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n"
QUAD_PLY = PLY_HEAD.replace("face 2", "face 1") + "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n"


def _eval_mesh(text: str | bytes | None, gt: str = PLY_HEAD + PLY_BODY) -> Callable[[Path], list[str]]:
    def setup(tmp: Path) -> list[str]:
        mesh = tmp / "mesh.ply"
        if isinstance(text, bytes):
            mesh.write_bytes(text)
        elif text is not None:
            mesh.write_text(text)
        (tmp / "gt.ply").write_text(gt)
        return ["eval", str(mesh), "--gt", str(tmp / "gt.ply"), "--views", "0", "-o",
                str(tmp / "metrics.json")]
    return setup


GT_TUM = "".join(f"{i * 0.1:.1f} {i * 0.01} 0 0 0 0 0 1\n" for i in range(10))


def _eval_traj(text: str | bytes | None, folder: bool = False) -> Callable[[Path], list[str]]:
    def setup(tmp: Path) -> list[str]:
        est = tmp / "est.tum"
        if folder:
            est.mkdir()
        elif isinstance(text, bytes):
            est.write_bytes(text)
        elif text is not None:
            est.write_text(text)
        (tmp / "gt.tum").write_text(GT_TUM)
        return ["eval", "--traj", str(est), "--gt-traj", str(tmp / "gt.tum"), "-o",
                str(tmp / "metrics.json")]
    return setup


def _config_file(text: str | None, folder: bool = False) -> Callable[[Path], list[str]]:
    def setup(tmp: Path) -> list[str]:
        path = tmp / "c.toml"
        if folder:
            path.mkdir()
        elif text is not None:
            path.write_text(text)
        return ["run", str(SAMPLE), "-o", str(tmp / "run"), "--preset", "tiny",
                "--config", str(path)]
    return setup


def _truncate(name: str) -> Callable[[Path], None]:
    def edit(seq: Path) -> None:
        data = (seq / name).read_bytes()
        (seq / name).write_bytes(data[: len(data) // 3])
    return edit


def _mesh_run(manifest: object | None = None, files: dict[str, bytes] | None = None,
              *extra: str) -> Callable[[Path], list[str]]:
    return lambda tmp: ["mesh", str(_run_folder(tmp, manifest, files)), *extra]


def _other_sequence_run(tmp: Path) -> list[str]:
    run = _run_folder(tmp)
    data = json.loads((run / "manifest.json").read_text())
    data["fingerprint"] = "0" * 16
    (run / "manifest.json").write_text(json.dumps(data))
    return ["run", str(SAMPLE), "-o", str(run), "--preset", "tiny"]


def _changed_settings_run(tmp: Path) -> list[str]:
    run = _run_folder(tmp)
    return ["run", str(SAMPLE), "-o", str(run), "--preset", "tiny", "--set",
            "tracking.iterations=9"]


def _garbage_db3(tmp: Path) -> Path:
    path = tmp / "garbage.db3"
    path.write_bytes(b"not sqlite at all")
    return path


def _colour_only(tmp: Path) -> Path:
    """A real RealSense recording of the sample's colour stream alone."""
    from slamcore.data.realsense.recorder import write_recording

    seq = Sequence(SAMPLE)
    return write_recording(tmp / "colour.db3", (seq.frame(i) for i in range(3)),
                           seq.intrinsics, seq.meta.depth_scale, paced=False, with_depth=False)


CASES = [
    # prepared sequences and folders
    Case("seq-missing", lambda t: ["run", str(t / "nope"), "-o", str(t / "run")],
         "does not exist", no_output="run"),
    Case("seq-is-file", lambda t: ["run", str(SAMPLE / "timestamps.txt"), "-o", str(t / "run")],
         "not a prepared sequence", no_output="run"),
    Case("seq-no-meta", lambda t: ["run", str(t), "-o", str(t / "run")],
         "no sequence.json", no_output="run"),
    Case("meta-not-json", _run_cmd(lambda s: (s / "sequence.json").write_text("{oops")),
         "is not valid JSON", no_output="run"),
    Case("meta-is-list", _run_cmd(_meta(lambda d: [d])), "must hold a JSON object",
         no_output="run"),
    Case("meta-missing-key", _run_cmd(_meta(lambda d: d.pop("depth_scale") and None)),
         "missing key 'depth_scale'", no_output="run"),
    Case("meta-wrong-type", _run_cmd(_meta(lambda d: d["intrinsics"].update(width="wide"))),
         "'intrinsics.width' must be an integer", no_output="run"),
    Case("meta-future-version", _run_cmd(_meta(lambda d: d.update(format_version=99))),
         "unsupported sequence format_version 99", no_output="run"),
    Case("frame-missing", _run_cmd(lambda s: (s / "rgb" / "000003.png").unlink()),
         "000003.png", no_output="run"),
    Case("depth-corrupt", _run_cmd(lambda s: (s / "depth" / "000000.png").write_bytes(b"xx")),
         "000000.png", no_output="run"),
    Case("depth-truncated", _run_cmd(_truncate("depth/000000.png")), "000000.png",
         no_output="run"),
    Case("timestamps-bad", _run_cmd(lambda s: (s / "timestamps.txt").write_text("a\nb\n")),
         "timestamps.txt", no_output="run"),
    Case("gt-tum-garbage", _run_cmd(lambda s: (s / "groundtruth.tum").write_text("1 2 x\n")),
         "groundtruth.tum", no_output="run"),
    # settings
    Case("set-pose-update-0", _sets("mapping.pose_update_every=0"),
         "'mapping.pose_update_every' must be at least 1", no_output="run"),
    Case("set-n-rays-3", _sets("mapping.n_rays=3"), "'mapping.n_rays' must be at least",
         no_output="run"),
    Case("set-frontend", _sets("tracking.frontend=orb"),
         "'tracking.frontend' must be one of none, open3d", no_output="run"),
    Case("set-weight-scale", _sets("render.weight_scale=paper"),
         "'render.weight_scale' must be one of", no_output="run"),
    Case("set-unknown-key", _sets("nosuch.key=1"), "'nosuch' is not a known key",
         no_output="run"),
    Case("set-not-a-number", _sets("tracking.iterations=abc"),
         "'tracking.iterations' must be an integer", no_output="run"),
    Case("set-no-equals", _sets("tracking.iterations"), "must look like section.key=value",
         no_output="run"),
    Case("set-negative-far", _sets("render.far=-2"), "'render.far' must be greater than 0",
         no_output="run"),
    Case("config-missing", _config_file(None), "does not exist", no_output="run"),
    Case("config-not-toml", _config_file("[tracking\niterations = "), "is not valid TOML",
         no_output="run"),
    Case("config-is-folder", _config_file(None, folder=True), "cannot be read",
         no_output="run"),
    Case("config-bad-value", _config_file("[mapping]\nn_rays = 0\n"),
         "'mapping.n_rays' must be at least", no_output="run"),
    Case("preset-unknown", lambda t: ["run", str(SAMPLE), "-o", str(t / "run"), "--preset",
                                      "nosuch"], "nosuch", no_output="run"),
    Case("decoder-unknown", lambda t: ["run", str(SAMPLE), "-o", str(t / "run"), "--decoder",
                                       "nosuch"], "nosuch", no_output="run"),
    Case("hidden-zero", lambda t: ["run", str(SAMPLE), "-o", str(t / "run"), "--hidden", "0"],
         "--hidden must be positive", no_output="run"),
    Case("device-unknown", lambda t: ["run", str(SAMPLE), "-o", str(t / "run"), "--device",
                                      "tpu"], "'system.device' must be one of",
         no_output="run"),
    Case("offline-without-realtime", lambda t: ["run", str(SAMPLE), "--offline"],
         "--offline needs --realtime", code=2),
    # run folders, killed runs
    Case("run-missing", lambda t: ["mesh", str(t / "nope")], "not a run folder"),
    Case("manifest-is-list", _mesh_run([1, 2]), "must hold a JSON object"),
    Case("manifest-not-json", _mesh_run("{"), "is not valid JSON"),
    Case("manifest-future", _mesh_run({"format_version": 99}), "format version 99"),
    Case("manifest-no-progress", _mesh_run({"format_version": 1, "sequence": "x"}),
         "malformed manifest"),
    Case("killed-before-checkpoint", _mesh_run(), "holds no field yet"),
    Case("killed-state-torn", _mesh_run(None, {"state.pt": b"PK\x03\x04torn"}),
         "state.pt cannot be read"),
    Case("field-pt-garbage", _mesh_run(None, {"field.pt": b"not torch"}),
         "field.pt cannot be read"),
    Case("resume-other-sequence", _other_sequence_run, "was made from another sequence"),
    Case("resume-other-settings", _changed_settings_run, "tracking.iterations: 5 -> 9"),
    Case("track-without-map", lambda t: ["track", str(SAMPLE), "-o", str(t / "run")],
         "not a run folder"),
    Case("mesh-bad-cull", _mesh_run(None, None, "--cull", "sideways"), "sideways"),
    Case("map-poses-missing", lambda t: ["map", str(SAMPLE), "-o", str(t / "run"), "--preset",
                                         "tiny", "--poses", str(t / "nope")], "nope"),
    Case("output-unwritable", lambda t: ["run", str(SAMPLE), "-o", "/proc/slam-run",
                                         "--preset", "tiny"], "/proc/slam-run"),
    # meshes
    Case("mesh-missing", _eval_mesh(None), "does not exist"),
    Case("mesh-is-folder", _folder_as_mesh,
         "manifest.json does not exist"),
    Case("mesh-not-ply", _eval_mesh("hello"), "is not a PLY file"),
    Case("ply-bad-count", _eval_mesh(PLY_HEAD.replace("vertex 4", "vertex four") + PLY_BODY),
         "malformed PLY element line"),
    Case("ply-bare-format", _eval_mesh(PLY_HEAD.replace("format ascii 1.0", "format")
                                       + PLY_BODY), "unsupported PLY format line"),
    Case("ply-unknown-list-type", _eval_mesh(PLY_HEAD.replace("uchar int", "uchar blob")
                                             + PLY_BODY), "malformed or truncated PLY"),
    Case("ply-no-xyz", _eval_mesh(PLY_HEAD.replace("float x", "float a") + PLY_BODY),
         "x, y, z must be vertex properties"),
    Case("ply-truncated", _eval_mesh(PLY_HEAD + PLY_BODY[:-10]), "malformed or truncated"),
    Case("ply-bad-index", _eval_mesh(PLY_HEAD + PLY_BODY.replace("0 2 3", "0 2 9")),
         "refers to a vertex that does not exist"),
    Case("ply-binary-garbage", _eval_mesh(PLY_HEAD.replace("ascii", "binary_little_endian")
                                          .encode() + b"\x01\x02"), "malformed or truncated"),
    Case("ply-quad-face", _eval_mesh(QUAD_PLY), "Acc. [cm]", code=0),
    # trajectories
    Case("traj-is-folder", _eval_traj(None, folder=True), "is a folder"),
    Case("traj-missing", _eval_traj(None), "does not exist"),
    Case("traj-garbage", _eval_traj("0.0 1 2 three 0 0 0 1\n"), "est.tum"),
    Case("traj-short-line", _eval_traj("0.0 1 2 3\n"), "est.tum"),
    Case("traj-binary", _eval_traj(bytes(range(256))), "est.tum"),
    Case("traj-no-overlap", _eval_traj("".join(f"{100 + i} 0 0 0 0 0 0 1\n" for i in range(10))),
         "timestamps"),
    # camera (pyrealsense2 is in the test extra; no camera is connected where tests run)
    Case("camera-bad-kind", lambda t: ["run", "--camera", "kinect", "-o", str(t / "run")],
         "--camera must be realsense", no_output="run"),
    Case("camera-none-connected", lambda t: ["run", "--camera", "realsense", "-o",
                                             str(t / "run")],
         "no RealSense camera is connected", no_output="run"),
    Case("camera-serial-missing", lambda t: ["run", "--camera", "realsense:123456789012",
                                             "-o", str(t / "run")],
         "no RealSense camera with serial 123456789012 is connected", no_output="run"),
    Case("camera-offline-live", lambda t: ["run", "--camera", "realsense", "--offline", "-o",
                                           str(t / "run")],
         "--offline plays a recording", no_output="run"),
    Case("camera-file-missing", lambda t: ["run", "--camera", f"realsense:{t / 'nope.db3'}",
                                           "-o", str(t / "run")],
         "does not exist", no_output="run"),
    Case("camera-not-a-recording", lambda t: ["run", "--camera",
                                              f"realsense:{_garbage_db3(t)}", "-o",
                                              str(t / "run")],
         "is not a RealSense recording", no_output="run"),
    Case("camera-no-depth", lambda t: ["run", "--camera", f"realsense:{_colour_only(t)}",
                                       "-o", str(t / "run")],
         "has no depth (z16) stream", no_output="run"),
    Case("camera-record-alone", lambda t: ["run", "--record", str(t / "rec"), "-o",
                                           str(t / "run")],
         "--record and --no-record go with --camera", code=2, no_output="run"),
    # prepare
    Case("prepare-missing", lambda t: ["prepare", str(t / "nope"), "-o", str(t / "out")],
         "nope", no_output="out"),
    Case("prepare-bad-frames", lambda t: ["prepare", "synthetic", "-o", str(t / "out"),
                                          "--frames", "a:b"], "--frames", code=2,
         no_output="out"),
    Case("prepare-bad-resize", lambda t: ["prepare", "synthetic", "-o", str(t / "out"),
                                          "--resize", "big"], "--resize", code=2,
         no_output="out"),
]


@dataclass(frozen=True)
class Outcome:
    code: int
    output: str
    created: bool


ENV = user_env(columns=400)  # one line stays one line


def _command(case: Case, tmp: Path) -> Command:
    tmp.mkdir(parents=True)
    return Command(case.setup(tmp), tmp, ENV)


def _created(case: Case, tmp: Path) -> bool:
    return case.no_output is not None and (tmp / case.no_output).exists()


@pytest.fixture(scope="module")
def outcomes(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory,
             ) -> dict[str, Outcome]:
    """Every selected case's outcome (only those `-k` selected), forked concurrently."""
    chosen = {item.callspec.params["case"].id for item in request.session.items
              if hasattr(item, "callspec")
              and isinstance(item.callspec.params.get("case"), Case)}
    base = tmp_path_factory.mktemp("bad")
    cases = [c for c in CASES if c.id in chosen]
    results = run_forked([_command(c, base / c.id) for c in cases],
                         workers=max(2, os.cpu_count() or 2))
    return {c.id: Outcome(r.returncode, r.stdout + r.stderr, _created(c, base / c.id))
            for c, r in zip(cases, results)}


def test_the_table_is_large_and_ids_are_unique() -> None:
    assert len(CASES) >= 40 and len({c.id for c in CASES}) == len(CASES)


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_is_one_clear_line(case: Case, outcomes: dict[str, Outcome]) -> None:
    got = outcomes[case.id]
    text = " ".join(got.output.split())  # rich may wrap long lines
    assert got.code == case.code, got.output
    assert "Traceback" not in got.output, got.output
    assert case.expect in text, got.output
    if case.code == 1:
        assert "error:" in got.output
        assert "failed unexpectedly" not in got.output, got.output  # a known error, not the net
    assert not got.created, f"{case.no_output} was created: {got.output}"


#: One case of each stage the forks run: a run refused at its first frame, a run folder
#: refused by `slam mesh`, and an evaluation that succeeds (it prints the metrics table).
PARITY = ["depth-corrupt", "manifest-not-json", "ply-quad-face"]


def _untimed(text: str) -> str:
    """`text` with its durations ("(0.4 s)") blanked: the one thing two runs may differ in."""
    return re.sub(r"\d+(\.\d+)? s\b", "_ s", text)


def _executable(case: Case, tmp: Path) -> subprocess.CompletedProcess[str]:
    command = _command(case, tmp)
    return slam(*command.args, cwd=command.cwd, env=command.env)


@pytest.mark.slow
def test_a_fork_answers_as_the_executable_does(tmp_path: Path) -> None:
    cases = [c for c in CASES if c.id in PARITY]
    assert len(cases) == len(PARITY)
    forked = run_forked([_command(c, tmp_path / "fork" / c.id) for c in cases])
    with ThreadPoolExecutor(max_workers=2) as pool:
        real = list(pool.map(lambda c: _executable(c, tmp_path / "exe" / c.id), cases))
    for case, fork, proc in zip(cases, forked, real):
        same = (fork.stdout + fork.stderr).replace(str(tmp_path / "fork"), str(tmp_path / "exe"))
        assert ((fork.returncode, _untimed(same))
                == (proc.returncode, _untimed(proc.stdout + proc.stderr))), case.id
        assert _created(case, tmp_path / "fork" / case.id) == _created(case, tmp_path / "exe"
                                                                         / case.id)


_FAULT = """
import sys
import slamcore.workflows.mesh
def boom(*args, **kwargs):
    raise ZeroDivisionError("integer modulo by zero")
slamcore.workflows.mesh.mesh_run = boom  # a bug deep in a stage (the CLI imports it lazily)
sys.argv = ["slam", *sys.argv[1:]]
from cli.app import main
main()
"""


@pytest.mark.slow
@pytest.mark.parametrize("debug", ["", "flag", "env"])
def test_an_unexpected_error_is_one_line_and_debug_shows_the_traceback(
        tmp_path: Path, debug: str) -> None:
    env = {k: v for k, v in os.environ.items() if k != "SLAM_DEBUG"}
    env["COLUMNS"] = "400"
    if debug == "env":
        env["SLAM_DEBUG"] = "1"
    args = [sys.executable, "-c", _FAULT, *(["--debug"] if debug == "flag" else []),
            "mesh", str(tmp_path / "RUN")]
    proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 1
    if debug:
        assert "Traceback" in proc.stderr and "ZeroDivisionError" in proc.stderr
    else:
        lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        assert lines == [f"error: `slam mesh` on {tmp_path / 'RUN'} failed unexpectedly: "
                         "ZeroDivisionError: integer modulo by zero (rerun with --debug or "
                         "SLAM_DEBUG=1 for the traceback)"], proc.stderr


def test_the_docs_list_every_case() -> None:
    table = (ROOT / "docs" / "errors.md").read_text()
    missing = [c.id for c in CASES if f"`{c.id}`" not in table]
    assert missing == [], f"add these to the bad-input table of docs/errors.md: {missing}"
