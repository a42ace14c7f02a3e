"""Archive or restore a sweep folder's results, whichever code version made the sweep.

    python -m benchmarks.sweep_archive archive SWEEP_DIR RESULTS_DIR
    python -m benchmarks.sweep_archive restore RESULTS_DIR SWEEP_DIR

A study pinned at an older commit (one whose settings this code version would refuse to
resume) is archived and restored with this script and run with its own commit's code
(benchmarks/results/ holds such an archive).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from slamcore.workflows.sweep.archive import archive_sweep, restore_sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=["archive", "restore"])
    parser.add_argument("source", type=Path)
    parser.add_argument("dest", type=Path)
    args = parser.parse_args()
    act = archive_sweep if args.action == "archive" else restore_sweep
    result = act(args.source, args.dest)
    print(f"{args.action}: {len(result.runs)} runs copied ({', '.join(result.runs) or '-'}); "
          f"left out: {', '.join(result.skipped) or '-'}")


if __name__ == "__main__":
    main()
