"""How OpenMP's idle threads wait between two parallel operations. GNU OpenMP (the one the
PyTorch wheels ship) reads this once, when torch loads it, so `slam` sets it before anything
imports torch, and scripts/env.sh exports the same for the tests and the benchmarks:

    eval "$(python -m slamcore.workflows.openmp)"

The default is OMP_WAIT_POLICY=PASSIVE: an idle thread sleeps at once. Threads that spin
instead burn the time of every other job on the same cores, and even a spin of a few tens
of microseconds made runs that share the cores slower. On a machine that runs nothing else
a short spin makes the final refinement faster, because eager PyTorch starts one small
parallel operation after another and a sleeping thread must be woken for each. There a
user may set GOMP_SPINCOUNT (libgomp counts about 100,000 spins a millisecond) or
OMP_WAIT_POLICY, and `slam` keeps it. Measurements: benchmarks/openmp_wait.py and the
docs/decisions/openmp-wait-policy.md "How OpenMP's idle threads wait".
"""

from __future__ import annotations

import os
from collections.abc import Mapping

#: The variables by which a user chooses how OpenMP waits; either one set keeps the user's.
WAIT_VARIABLES = ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")
#: What `slam` sets when the user has set neither.
DEFAULT = {"OMP_WAIT_POLICY": "PASSIVE"}


def default_waiting(environ: Mapping[str, str]) -> dict[str, str]:
    """The variables to add to `environ` before OpenMP loads: DEFAULT, or nothing when the
    user has set OMP_WAIT_POLICY or GOMP_SPINCOUNT."""
    if any(name in environ for name in WAIT_VARIABLES):
        return {}
    return dict(DEFAULT)


def shell_exports(environ: Mapping[str, str]) -> str:
    """`default_waiting` as lines for a POSIX shell's eval."""
    return "".join(f"export {name}={value}\n"
                   for name, value in default_waiting(environ).items())


if __name__ == "__main__":
    print(shell_exports(os.environ), end="")
