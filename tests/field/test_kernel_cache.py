"""The kernel build survives being killed, never waits on a lock, and is keyed by the torch
installation and source, not by the ninja on PATH (slamcore.field.kernel_cache)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

import pytest

from slamcore.field.kernel_cache import build_key, cached_extension, remove_abandoned

TINY_SOURCE = """
#include <pybind11/pybind11.h>
int add(int a, int b) { return a + b; }
PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) { m.def("add", &add); }
"""


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_abandoned_build_of_a_dead_process_is_removed_and_a_live_ones_kept(tmp_path: Path) -> None:
    dead = tmp_path / f"k.build-{_dead_pid()}-abc"
    live = tmp_path / f"k.build-{os.getppid()}-def"
    other = tmp_path / "other.build-1-x"
    for folder in (dead, live, other):
        folder.mkdir()
        (folder / "lock").write_text("")
    assert remove_abandoned(tmp_path, "k") == [dead]
    assert not dead.exists() and live.exists() and other.exists()


def test_interrupted_build_leaves_nothing_that_blocks_the_next(tmp_path: Path) -> None:
    def interrupted(name: str, sources: Sequence[Path], folder: Path) -> ModuleType:
        (folder / "lock").write_text("")  # what torch's own builder leaves behind
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        cached_extension("k", [], interrupted, root=tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_incomplete_final_folder_is_rebuilt(tmp_path: Path) -> None:
    (tmp_path / "k").mkdir()
    (tmp_path / "k" / "lock").write_text("")
    built: list[Path] = []

    def fake(name: str, sources: Sequence[Path], folder: Path) -> ModuleType:
        built.append(folder)
        (folder / f"{name}.so").write_text("not really")
        return ModuleType(name)

    module = cached_extension("k", [], fake, root=tmp_path)
    assert module.__name__ == "k" and len(built) == 1
    assert (tmp_path / "k" / "k.so").read_text() == "not really"
    assert not (tmp_path / "k" / "lock").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["k"]


def test_key_follows_source_and_flags_not_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               ) -> None:
    src = tmp_path / "a.cpp"
    src.write_text("int x;")
    key = build_key([src], ["-O3"], "cpu1")
    monkeypatch.setenv("PATH", "/nonexistent")  # another ninja (or none) on PATH
    assert build_key([src], ["-O3"], "cpu1") == key
    assert build_key([src], ["-O2"], "cpu1") != key
    assert build_key([src], ["-O3"], "cpu2") != key
    src.write_text("int y;")
    assert build_key([src], ["-O3"], "cpu1") != key


_BUILDER = textwrap.dedent("""
    import sys
    from pathlib import Path
    from slamcore.field.kernel_cache import cached_extension, torch_build
    src = Path(sys.argv[1])
    m = cached_extension("slamcore_probe", [src], torch_build(["-O0"], []))
    print("sum", m.add(2, 3))
""")


def _builder(src: Path, ext: Path, path: str | None = None) -> subprocess.Popen[str]:
    env = {**os.environ, "TORCH_EXTENSIONS_DIR": str(ext)}
    if path is not None:
        env["PATH"] = path
    return subprocess.Popen([sys.executable, "-c", _BUILDER, str(src)], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)


@pytest.mark.slow
@pytest.mark.kernel_build
def test_real_build_killed_mid_compile_then_next_build_succeeds(tmp_path: Path) -> None:
    src = tmp_path / "probe.cpp"
    src.write_text(TINY_SOURCE)
    ext = tmp_path / "ext"
    first = _builder(src, ext)
    deadline = time.monotonic() + 120
    while not any(ext.glob("slamcore_probe.build-*/*.ninja")):  # the compiler is running
        assert first.poll() is None, first.communicate()[0]
        assert time.monotonic() < deadline, "the build never started"
        time.sleep(0.05)
    time.sleep(0.5)
    os.killpg(first.pid, signal.SIGKILL)
    first.wait()
    assert not (ext / "slamcore_probe").exists()  # nothing half-built in place
    second = _builder(src, ext)
    out = second.communicate(timeout=300)[0]  # a stale lock would make this wait forever
    assert second.returncode == 0 and "sum 5" in out, out
    assert [p.name for p in ext.iterdir()] == ["slamcore_probe"]  # the killed one's folder gone
    # Built once: a third process loads it without ninja or a compiler on PATH.
    third = _builder(src, ext, path="/nonexistent")
    out = third.communicate(timeout=120)[0]
    assert third.returncode == 0 and "sum 5" in out, out

