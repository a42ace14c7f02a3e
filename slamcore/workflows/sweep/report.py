"""The sweep's report in the thesis' form: one row per variant (decoder, width, depth) with
the mean and standard deviation over seeds of each headline metric, the improvement in %
over the `relu` baseline in the thesis' convention, and the Welch t-test p-value of the
difference; markdown (best mean per metric in bold) and CSV. The charts are eval's
comparison charts of the per-variant means.

Convention: the markdown shows eval's units (cm, %, s: `slamcore.eval.report.COLUMNS`); the
CSV keeps metrics.json's units (m, %, s) under the metrics.json key names. Standard
deviations are sample deviations (ddof = 1), absent with one seed. Improvement (the thesis'
Table 7.1 convention) is 100 * (baseline - mean) / baseline for lower-is-better metrics and
100 * (mean - baseline) / baseline for the completion ratio: positive is better. The CSV
also keeps the signed change "vs_baseline_pct" = 100 * (mean - baseline) / baseline.
"Variation ratio" is 100 - completion ratio (the thesis never defines it; its figures equal
that). A run without metrics (failed, or not run yet) is listed as missing, and a mean over
fewer values than the variant's planned seeds says so in its cell ("n=2/3").
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats as scipy_stats

from slamcore.eval.compare import compare
from slamcore.eval.report import COLUMNS, Headline, markdown_table
from slamcore.utils.atomic import atomic_write_text

#: 100 - completion ratio: the thesis' "Variation Ratio" (lower is better).
VARIATION_RATIO = ("variation_ratio", "Variation ratio [%]", 1.0, True)

#: The thesis' table columns (eval's COLUMNS without fps, the variation ratio after the
#: completion ratio): key, title, factor to the shown unit, lower is better.
REPORT_COLUMNS = tuple(
    col for c in COLUMNS if c[0] != "fps"
    for col in ((c, VARIATION_RATIO) if c[0] == "completion_ratio" else (c,)))

#: The p-value below which a cell is marked significant ("*").
SIGNIFICANCE = 0.05

IMPROVEMENT_NOTE = (
    "In brackets: the improvement over `relu` in the thesis' convention, "
    "100·(relu − variant)/relu for lower-is-better columns and 100·(variant − relu)/relu "
    "for Comp. ratio, so positive is better; then the Welch t-test p-value of the "
    f"difference over seeds (* below {SIGNIFICANCE}; none with fewer than 2 seeds a side).")


@dataclass(frozen=True)
class RunResult:
    """One run's identity in the grid and its headline metrics (None: it failed)."""

    name: str
    variant: str
    baseline: str  # the variant label this one is compared against
    decoder: str
    hidden: int
    layers: str  # "sdf/colour" linear layers, or one number when equal
    seed: int
    headline: Headline | None
    status: str = ""  # done | skipped | failed | not run (sweep.json's, for missing runs)
    error: str = ""

    @property
    def missing(self) -> str:
        """Why this run has no metrics ("" when it has them)."""
        if self.headline is not None:
            return ""
        return "failed" if self.status == "failed" else "not run"


@dataclass(frozen=True)
class MetricStats:
    """One metric of one variant over its seeds (stored units). `expected`: the variant's
    planned seeds (`n` below it: some runs are missing)."""

    mean: float | None
    std: float | None
    n: int
    vs_baseline_pct: float | None
    improvement_pct: float | None = None
    p_value: float | None = None
    expected: int = 0


@dataclass(frozen=True)
class VariantRow:
    """One report row. `stats` is aligned with `REPORT_COLUMNS`."""

    variant: str
    decoder: str
    hidden: int
    layers: str
    seeds: tuple[int, ...]  # the seeds with metrics
    stats: tuple[MetricStats, ...]
    expected: int = 0  # planned seeds
    missing: tuple[tuple[int, str], ...] = ()  # (seed, "failed" | "not run")


@dataclass(frozen=True)
class SweepReport:
    rows: tuple[VariantRow, ...]
    table: str  # the markdown table of `rows`
    written: tuple[Path, ...]


def mean_std(values: list[float | None]) -> tuple[float | None, float | None, int]:
    """Mean, sample standard deviation (None below two values) and count of the finite
    values."""
    real = [v for v in values if v is not None and math.isfinite(v)]
    if not real:
        return None, None, 0
    arr = np.asarray(real, dtype=np.float64)
    std = float(arr.std(ddof=1)) if len(real) > 1 else None
    return float(arr.mean()), std, len(real)


def percent_change(value: float | None, baseline: float | None) -> float | None:
    """100 * (value - baseline) / |baseline|; None when either is missing or baseline is 0."""
    if value is None or baseline is None or baseline == 0:
        return None
    return 100.0 * (value - baseline) / abs(baseline)


def improvement(value: float | None, baseline: float | None, lower_better: bool
                ) -> float | None:
    """The thesis' convention: 100 * (baseline - value) / |baseline| when lower is better,
    the opposite sign otherwise; positive is better."""
    change = percent_change(value, baseline)
    if change is None:
        return None
    return -change if lower_better else change


def welch_p(a: list[float], b: list[float]) -> float | None:
    """Two-sided Welch t-test p-value of mean(a) != mean(b); None with fewer than two values
    on a side or when it is undefined (both samples without spread)."""
    if len(a) < 2 or len(b) < 2 or (np.ptp(a) == 0 and np.ptp(b) == 0):
        return None
    with warnings.catch_warnings():  # scipy warns about a sample without spread
        warnings.simplefilter("ignore", RuntimeWarning)
        p = float(scipy_stats.ttest_ind(a, b, equal_var=False).pvalue)
    return p if math.isfinite(p) else None


def metric_value(h: Headline, key: str) -> float | None:
    """A report column's value for one run: a metrics.json key, or the variation ratio."""
    if key == VARIATION_RATIO[0]:
        return None if h.completion_ratio is None else 100.0 - h.completion_ratio
    return getattr(h, key)


def _group(results: list[RunResult]) -> dict[str, list[RunResult]]:
    groups: dict[str, list[RunResult]] = {}
    for r in results:
        groups.setdefault(r.variant, []).append(r)
    return groups


def _values(runs: list[RunResult]) -> list[list[float]]:
    """Per report column, the finite values of the runs that have metrics."""
    ok = [r.headline for r in runs if r.headline is not None]
    columns = []
    for key, *_ in REPORT_COLUMNS:
        values = (metric_value(h, key) for h in ok)
        columns.append([v for v in values if v is not None and math.isfinite(v)])
    return columns


def _stats(values: list[float], base: list[float] | None, lower: bool, expected: int
           ) -> MetricStats:
    m, s, n = mean_std(list(values))
    b = mean_std(list(base))[0] if base is not None else None
    return MetricStats(m, s, n, percent_change(m, b), improvement(m, b, lower),
                       welch_p(values, base) if base is not None else None, expected)


def aggregate(results: list[RunResult]) -> list[VariantRow]:
    """Rows per variant (in first-seen order), each metric against the run's baseline
    variant when that variant is in the results and is not the row itself."""
    groups = _group(results)
    values = {variant: _values(runs) for variant, runs in groups.items()}
    rows = []
    for variant, runs in groups.items():
        first = runs[0]
        base = values.get(first.baseline) if first.baseline != variant else None
        stats = tuple(_stats(v, base[i] if base else None, col[3], len(runs))
                      for i, (v, col) in enumerate(zip(values[variant], REPORT_COLUMNS)))
        rows.append(VariantRow(variant, first.decoder, first.hidden, first.layers,
                               tuple(r.seed for r in runs if r.headline is not None), stats,
                               len(runs), tuple((r.seed, r.missing) for r in runs
                                                if r.headline is None)))
    return rows


def best_indices(rows: list[VariantRow]) -> list[set[int]]:
    """Per report column, the rows whose mean is the best (ties: all of them; empty when no
    row has a value)."""
    best: list[set[int]] = []
    for i, (_, _, _, lower) in enumerate(REPORT_COLUMNS):
        means = {j: r.stats[i].mean for j, r in enumerate(rows) if r.stats[i].mean is not None}
        target = (min if lower else max)(means.values()) if means else None  # type: ignore[type-var]
        best.append({j for j, m in means.items() if m == target})
    return best


def p_text(p: float) -> str:
    """`p=0.012*` (the mark below `SIGNIFICANCE`)."""
    return f"p={p:.2g}{'*' if p < SIGNIFICANCE else ''}"


def cell_text(s: MetricStats, factor: float) -> str:
    """`mean ± std (+x.x%, p=0.01*) n=2/3` in the shown unit (`factor` from `REPORT_COLUMNS`):
    the improvement (thesis convention), the p-value when defined, the count when values are
    missing; `-` if absent."""
    if s.mean is None:
        return "-"
    text = f"{s.mean * factor:.3f}"
    if s.std is not None:
        text += f" ± {s.std * factor:.3f}"
    extra = [f"{s.improvement_pct:+.1f}%"] if s.improvement_pct is not None else []
    if s.p_value is not None:
        extra.append(p_text(s.p_value))
    if extra:
        text += f" ({', '.join(extra)})"
    if s.n < s.expected:
        text += f" n={s.n}/{s.expected}"
    return text


def seeds_text(row: VariantRow) -> str:
    """`3`, or `2/3` when runs are missing."""
    n = len(row.seeds)
    return str(n) if n >= row.expected else f"{n}/{row.expected}"


def missing_text(row: VariantRow) -> str:
    """`s1 failed, s2 not run`, or "" when no run is missing."""
    return ", ".join(f"s{seed} {why}" for seed, why in row.missing)


def row_cells(row: VariantRow) -> list[str]:
    """The metric cells of one row, aligned with `REPORT_COLUMNS`."""
    return [cell_text(s, col[2]) for s, col in zip(row.stats, REPORT_COLUMNS)]


def markdown_report_table(rows: list[VariantRow]) -> str:
    """The thesis' table: mean ± std over seeds, (improvement %, p-value); best mean in
    bold; a `missing` column when any planned run has no metrics."""
    best = best_indices(rows)
    gaps = any(r.missing for r in rows)
    head = ("| variant | decoder | hidden | layers | seeds | "
            + " | ".join(c[1] for c in REPORT_COLUMNS) + " |" + (" missing |" if gaps else ""))
    lines = [head, "|---|---|---:|---:|---:|" + "---:|" * len(REPORT_COLUMNS)
             + ("---|" if gaps else "")]
    for j, r in enumerate(rows):
        cells = [f"**{text}**" if len(rows) > 1 and j in best[i] else text
                 for i, text in enumerate(row_cells(r))]
        lines.append(f"| {r.variant} | {r.decoder} | {r.hidden} | {r.layers} | "
                     f"{seeds_text(r)} | " + " | ".join(cells) + " |"
                     + (f" {missing_text(r) or '-'} |" if gaps else ""))
    return "\n".join(lines) + "\n"


def _num(value: float | None) -> str:
    return "" if value is None else repr(value)


def csv_report(rows: list[VariantRow]) -> str:
    """One line per variant; per metric key `<key>_mean`, `<key>_std`, `<key>_n`,
    `<key>_vs_baseline_pct` (signed change), `<key>_improvement_pct` (thesis convention),
    `<key>_p_value` in metrics.json's units (m, %, s); `expected` planned seeds, `missing`."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    parts = ("mean", "std", "n", "vs_baseline_pct", "improvement_pct", "p_value")
    metric_cols = [f"{key}_{part}" for key, *_ in REPORT_COLUMNS for part in parts]
    writer.writerow(["variant", "decoder", "hidden", "layers", "seeds", "n", "expected",
                     "missing", *metric_cols])
    for r in rows:
        values = [_num(v) if not isinstance(v, int) else str(v) for s in r.stats
                  for v in (s.mean, s.std, s.n, s.vs_baseline_pct, s.improvement_pct,
                            s.p_value)]
        writer.writerow([r.variant, r.decoder, r.hidden, r.layers,
                         " ".join(map(str, r.seeds)), len(r.seeds), r.expected,
                         missing_text(r), *values])
    return buf.getvalue()


def _mean_headline(row: VariantRow) -> Headline:
    keys = {f.name for f in dataclasses.fields(Headline)}
    return Headline(**{key: s.mean for (key, *_), s in zip(REPORT_COLUMNS, row.stats)
                       if key in keys})


def missing_section(results: list[RunResult]) -> str:
    """`## Missing runs` with each run's reason and error, or "" when none is missing."""
    gone = [r for r in results if r.headline is None]
    if not gone:
        return ""
    lines = [f"- {r.name}: {r.missing}" + (f": {r.error}" if r.error else "") for r in gone]
    return ("\n## Missing runs\n\nThese runs have no metrics; the rows above average the "
            "others and say so (n=k/N).\n\n" + "\n".join(lines) + "\n")


def write_report(out_dir: Path, results: list[RunResult], preamble: str) -> SweepReport:
    """report.md, report.csv, and eval's comparison (compare.md/json, compare_bars.png,
    compare_normalised.png) of the per-variant means, all in `out_dir`."""
    rows = aggregate(results)
    table = markdown_report_table(rows)
    done = [r for r in results if r.headline is not None]
    per_run = markdown_table([r.name for r in done], [r.headline for r in done])  # type: ignore
    text = f"{preamble}\n\n{table}\n## Per run\n\n{per_run}" + missing_section(results)
    written = [atomic_write_text(Path(out_dir) / "report.md", text),
               atomic_write_text(Path(out_dir) / "report.csv", csv_report(rows))]
    charted = [r for r in rows if any(s.mean is not None for s in r.stats)]
    if charted:
        comparison = compare([r.variant for r in charted], [_mean_headline(r) for r in charted],
                             Path(out_dir))
        written += list(comparison.written)
    return SweepReport(tuple(rows), table, tuple(written))
