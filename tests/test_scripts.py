"""scripts/demo and scripts/test detect a missing libusb-1.0 and print the one command that
installs it (scripts/check-system.sh, sourced by scripts/env.sh)."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _fake_bin(tmp: Path, ldconfig_output: str) -> str:
    """A PATH whose `ldconfig -p` prints `ldconfig_output` and whose apt-get exists."""
    tmp.mkdir(exist_ok=True)
    for name, body in (("ldconfig", f"printf '%s' '{ldconfig_output}'"), ("apt-get", "exit 0")):
        tool = tmp / name
        tool.write_text(f"#!/bin/sh\n{body}\n")
        tool.chmod(tool.stat().st_mode | stat.S_IEXEC)
    return f"{tmp}:/usr/bin:/bin"


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the check is for Linux")
@pytest.mark.parametrize("script", ["scripts/demo", "scripts/test"])
def test_missing_libusb_prints_the_install_command(tmp_path: Path, script: str) -> None:
    env = {**os.environ, "PATH": _fake_bin(tmp_path / "bin", "libfoo.so.1 => /x\n")}
    proc = subprocess.run(["bash", str(ROOT / script), "--help"], capture_output=True,
                          text=True, env=env, timeout=60)
    assert proc.returncode == 1
    assert "libusb-1.0 is missing" in proc.stderr
    assert "sudo apt-get install -y libusb-1.0-0" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.slow
def test_present_libusb_passes_the_check(tmp_path: Path) -> None:
    env = {**os.environ,
           "PATH": _fake_bin(tmp_path / "bin", "libusb-1.0.so.0 (libc6,x86-64) => /lib\n")}
    proc = subprocess.run(["bash", "-c", f". {ROOT / 'scripts' / 'check-system.sh'}; echo ok"],
                          capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


@pytest.mark.slow
def test_present_libusb_passes_under_pipefail_with_a_long_cache(tmp_path: Path) -> None:
    """`.ci/run` sources the check with `set -o pipefail`: a `grep -q` that stops reading at
    an early match made `ldconfig` die of SIGPIPE there, and the check failed at random."""
    lines = "libusb-1.0.so.0 (libc6,x86-64) => /lib\n" + "libother.so.1 => /x\n" * 20000
    bin_dir = tmp_path / "bin"
    path = _fake_bin(bin_dir, "")
    (bin_dir / "cache.txt").write_text(lines)
    (bin_dir / "ldconfig").write_text(f"#!/bin/sh\ncat '{bin_dir / 'cache.txt'}'\n")
    script = f"set -euo pipefail; . {ROOT / 'scripts' / 'check-system.sh'}; echo ok"
    for _ in range(5):
        proc = subprocess.run(["bash", "-c", script], capture_output=True, text=True,
                              env={**os.environ, "PATH": path}, timeout=60)
        assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr
