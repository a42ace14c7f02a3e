"""`slam run --viewer`: the .rrd stream through the real `slam` command, bad input, and no
cost (no import of rerun) when the viewer is off."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.cli.slam_subprocess import slam


@pytest.mark.slow
def test_viewer_saves_a_stream_with_the_expected_entities(tiny_sequence: Path,
                                                          tmp_path: Path) -> None:
    pytest.importorskip("rerun", reason="rerun-sdk (the viewer extra) is not installed")
    from rerun.chunk import RrdReader

    rrd = tmp_path / "live.rrd"
    result = slam("run", str(tiny_sequence), "-o", str(tmp_path / "run"), "--preset", "tiny",
                  "--viewer", f"rerun:{rrd}")
    assert result.returncode == 0, result.stderr
    assert rrd.is_file() and rrd.stat().st_size > 0
    chunks = list(RrdReader(rrd).stream())
    paths = {c.entity_path.lstrip("/") for c in chunks}
    expected = {"world/camera", "world/camera/image", "world/camera/image/rgb",
                "world/camera/image/depth", "world/trajectory/estimated",
                "world/trajectory/gt", "world/keyframes", "world/mesh"}
    assert expected <= paths, expected - paths
    rgb_rows = sum(c.num_rows for c in chunks if c.entity_path.endswith("image/rgb"))
    assert rgb_rows == 12  # one colour frame per processed frame


@pytest.mark.slow
def test_bad_viewer_values_are_one_line(tiny_sequence: Path, tmp_path: Path) -> None:
    result = slam("run", str(tiny_sequence), "-o", str(tmp_path / "r"), "--preset", "tiny",
                  "--viewer", "pangolin")
    assert result.returncode == 1
    assert "--viewer must be 'rerun' or 'rerun:FILE.rrd'" in result.stderr
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_viewer_without_rerun_says_how_to_install_it(tiny_sequence: Path, tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    fake = tmp_path / "site" / "rerun"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('rerun-sdk is absent')\n")
    monkeypatch.setenv("PYTHONPATH", str(fake.parent))
    result = slam("run", str(tiny_sequence), "-o", str(tmp_path / "r"), "--preset", "tiny",
                  "--viewer", "rerun")
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert "pip install rerun-sdk" in result.stderr


@pytest.mark.slow
def test_no_viewer_imports_no_rerun(tiny_sequence: Path, tmp_path: Path) -> None:
    code = (
        "import sys\n"
        "from pathlib import Path\n"
        "from slamcore.config import build_config\n"
        "from slamcore.workflows.run.slam import SlamJob, run_job\n"
        "import cli.app\n"
        f"run_job(SlamJob(Path({str(tiny_sequence)!r}), Path({str(tmp_path / 'r')!r}), "
        "build_config('tiny'), 'slam', stop_after=2))\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rerun', 'rerun_bindings')))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "[]"
