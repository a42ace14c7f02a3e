"""How OpenMP's idle threads wait: `slam` and scripts/env.sh set OMP_WAIT_POLICY=PASSIVE
before torch loads OpenMP, and keep a user's own choice (OMP_WAIT_POLICY or GOMP_SPINCOUNT:
on a machine that runs nothing else a short spin is faster; docs/decisions/openmp-wait-policy.md
"How OpenMP's idle threads wait")."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from slamcore.workflows.openmp import WAIT_VARIABLES, default_waiting, shell_exports

ROOT = Path(__file__).resolve().parents[2]
ENV_LINE = 'eval "$(python -m slamcore.workflows.openmp)"'


def _env(**chosen: str) -> dict[str, str]:
    """This process' environment without the wait variables, plus `chosen`."""
    env = {k: v for k, v in os.environ.items() if k not in WAIT_VARIABLES}
    return {**env, **chosen}


def test_nothing_set_gives_passive_waiting() -> None:
    assert default_waiting({}) == {"OMP_WAIT_POLICY": "PASSIVE"}
    assert shell_exports({}) == "export OMP_WAIT_POLICY=PASSIVE\n"


@pytest.mark.parametrize("name, value", [("OMP_WAIT_POLICY", "PASSIVE"),
                                         ("OMP_WAIT_POLICY", "active"),
                                         ("GOMP_SPINCOUNT", "0")])
def test_a_users_choice_is_kept(name: str, value: str) -> None:
    assert default_waiting({name: value}) == {}
    assert shell_exports({name: value}) == ""


def _entry_sees(env: dict[str, str]) -> list[str]:
    code = ("import os, sys; import cli.app; "
            "print(os.environ.get('GOMP_SPINCOUNT'), os.environ.get('OMP_WAIT_POLICY'), "
            "'torch' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.split()


def test_the_slam_entry_sets_the_policy_before_torch_is_loaded() -> None:
    assert _entry_sees(_env()) == ["None", "PASSIVE", "False"]


@pytest.mark.parametrize("chosen, expected", [({"OMP_WAIT_POLICY": "ACTIVE"},
                                               ["None", "ACTIVE", "False"]),
                                              ({"GOMP_SPINCOUNT": "10000"},
                                               ["10000", "None", "False"])])
def test_the_slam_entry_keeps_a_users_choice(chosen: dict[str, str],
                                             expected: list[str]) -> None:
    assert _entry_sees(_env(**chosen)) == expected


@pytest.mark.slow
@pytest.mark.parametrize("chosen, expected", [({}, "PASSIVE unset"),
                                              ({"OMP_WAIT_POLICY": "ACTIVE"}, "ACTIVE unset"),
                                              ({"GOMP_SPINCOUNT": "500"}, "unset 500")])
def test_env_sh_exports_the_same(chosen: dict[str, str], expected: str) -> None:
    """scripts/env.sh's line, run by bash, exports what `slam` would set."""
    assert ENV_LINE in (ROOT / "scripts" / "env.sh").read_text().splitlines()
    script = f'{ENV_LINE}; echo "${{OMP_WAIT_POLICY:-unset}} ${{GOMP_SPINCOUNT:-unset}}"'
    env = {**_env(**chosen), "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"}
    proc = subprocess.run(["bash", "-c", script], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == expected
