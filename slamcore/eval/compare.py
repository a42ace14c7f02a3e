"""A comparison of several runs' headline metrics: a markdown table, a JSON file, bar charts
per metric and a normalised comparison chart (like the thesis' Table 6.1)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from slamcore.errors import EvaluationError
from slamcore.eval.plots import plot_compare_bars, plot_compare_normalised
from slamcore.eval.report import Headline, markdown_table
from slamcore.utils.atomic import atomic_write_text


@dataclass(frozen=True)
class Comparison:
    table: str
    written: tuple[Path, ...]


def compare(labels: list[str], rows: list[Headline], out_dir: Path) -> Comparison:
    """Write compare.md, compare.json, compare_bars.png and compare_normalised.png."""
    if not rows:
        raise EvaluationError("nothing to compare: no runs given")
    if not any(r.present() for r in rows):
        raise EvaluationError(f"none of the runs {', '.join(labels)} has any metric")
    out_dir = Path(out_dir)
    table = markdown_table(labels, rows)
    data = [{"run": label, **row.present()} for label, row in zip(labels, rows)]
    written = (
        atomic_write_text(out_dir / "compare.md", table),
        atomic_write_text(out_dir / "compare.json", json.dumps(data, indent=2) + "\n"),
        plot_compare_bars(labels, rows, out_dir / "compare_bars.png"),
        plot_compare_normalised(labels, rows, out_dir / "compare_normalised.png"),
    )
    return Comparison(table=table, written=written)
