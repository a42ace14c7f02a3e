"""`slam sweep [SEQUENCE] -o SWEEP_DIR --decoders A,B,... [--hidden 32,64] [--layers 2,4]
[--color-hidden N] [--color-layers N] | --variants SPEC [--seeds N] [--workers N]
[--backend local|ray] [--report-only]`: the decoder ablation study."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich import box
from rich.table import Table

from cli.common import console, literal, out, print_written, user_errors
from cli.options import DEVICE, PRESET, SEQUENCE, SETS
from cli.progress import progress_bar
from slamcore.config import DECODER_PRESETS
from slamcore.workflows.progress import ProgressEvent
from slamcore.workflows.sweep.plan import (
    BACKENDS,
    SweepSpec,
    check_spec,
    parse_ints,
    parse_names,
    parse_variants,
)

if TYPE_CHECKING:  # the workflows import torch: only inside the command (fast --help)
    from slamcore.workflows.sweep.report import VariantRow
    from slamcore.workflows.sweep.sweep import SweepResult


def _spec(sequence: Path, out_dir: Path | None, grid: tuple[str | None, str | None, str | None],
          colour: tuple[int | None, int | None], variants: str | None, seeds: int,
          preset: str | None, workers: int, backend: str, ray_address: str | None, device: str,
          sets: list[str], eval_points: int | None, eval_views: int | None) -> SweepSpec:
    from slamcore.workflows.run.inputs import suggest_preset
    from slamcore.workflows.run.slam import default_run_dir

    decoders, hidden, layers = grid
    if (decoders is None) == (variants is None):
        raise typer.BadParameter("give either --decoders (a grid) or --variants (a list)",
                                 param_hint="--decoders / --variants")
    spec = SweepSpec(
        sequence=sequence, out=out_dir or default_run_dir(sequence).parent / "sweep",
        decoders=(parse_names(decoders, "--decoders", tuple(DECODER_PRESETS))
                  if decoders is not None else ()),
        hidden=parse_ints(hidden, "--hidden"),
        layers=parse_ints(layers, "--layers"), seeds=seeds,
        preset=preset or suggest_preset(sequence),
        overrides=(f"system.device={device}", *sets), eval_points=eval_points,
        eval_views=eval_views, workers=workers, backend=backend, ray_address=ray_address,
        color_hidden=colour[0], color_layers=colour[1],
        variants=parse_variants(variants) if variants is not None else ())
    check_spec(spec)  # before the progress bar starts
    return spec


def _drive(spec: SweepSpec) -> SweepResult:
    from slamcore.workflows.sweep.sweep import run_sweep

    with progress_bar() as bar:
        task = bar.add_task("sweep", total=None, info="")

        def update(ev: ProgressEvent) -> None:
            bar.update(task, completed=ev.done, total=ev.total, info=literal(ev.message))

        return run_sweep(spec, update)


#: Short column titles for the terminal (report.md has the full ones).
SHORT = {"accuracy_m": "Acc\ncm", "completion_m": "Comp\ncm", "completion_ratio": "Ratio\n%",
         "depth_l1_m": "Depth\nL1 cm", "ate_rmse_m": "ATE\ncm", "duration_s": "Time\ns"}


def _table(rows: list[VariantRow]) -> Table:
    """The report's rows: mean, ± std over seeds and (% vs relu) stacked in each cell; the
    best mean in bold green."""
    from slamcore.workflows.sweep.report import (
        IMPROVEMENT_NOTE,
        REPORT_COLUMNS,
        best_indices,
        row_cells,
        seeds_text,
    )

    table = Table(title="decoder sweep: mean, ± std over seeds; ↓ lower / ↑ higher is "
                  f"better. {IMPROVEMENT_NOTE}", box=box.SIMPLE_HEAD, pad_edge=False,
                  collapse_padding=True)
    table.add_column("variant", overflow="fold")
    for key, _, _, lower in REPORT_COLUMNS:
        table.add_column(literal(f"{SHORT.get(key, key)} {'↓' if lower else '↑'}"),
                         justify="right", no_wrap=True)
    best = best_indices(rows)
    for j, row in enumerate(rows):
        cells = []
        for i, text in enumerate(row_cells(row)):
            text = text.replace(" ± ", "\n±").replace(" (", "\n(").replace(" n=", "\nn=")
            bold = len(rows) > 1 and j in best[i]
            text = literal(text)
            cells.append(f"[bold green]{text}[/]" if bold else text)
        seeds = f"{seeds_text(row)} seed{'s' if row.expected != 1 else ''}"
        table.add_row(f"{literal(row.variant)}\n[dim]{row.layers} layers, {seeds}[/]", *cells)
    return table


def _report(result: SweepResult) -> None:
    out.print(_table(list(result.report.rows)))
    print_written(list(result.written))
    counts = {s: sum(r.status == s for r in result.manifest.runs) for s in ("done", "skipped")}
    out.print(f"{counts['done']} runs done, {counts['skipped']} already finished (skipped)",
              highlight=False)
    if result.failed:
        for entry in result.failed:
            console.print(f"[bold red]failed:[/] {literal(entry.name)}: {literal(entry.error)}",
                          highlight=False,
                          soft_wrap=True)
        console.print(f"[bold red]error:[/] {len(result.failed)} of {len(result.manifest.runs)} "
                      f"runs failed (see {literal(result.sweep_dir / 'sweep.json')}); rerun the same "
                      "command to retry them", highlight=False, soft_wrap=True)
        raise typer.Exit(code=1)


@user_errors
def sweep_cmd(
    sequence: Path = SEQUENCE,
    out_dir: Path | None = typer.Option(
        None, "-o", "--out", help="Sweep folder (default: ./slam-out/<name>/sweep)."),
    decoders: str | None = typer.Option(
        None, "--decoders",
        help=f"Comma-separated decoder variants ({', '.join(DECODER_PRESETS)}); the grid "
        "is decoders x --hidden x --layers."),
    hidden: str | None = typer.Option(
        None, "--hidden", help="Comma-separated hidden widths (default: each variant's "
        "own, e.g. 128 for swish-selu-mish-alt)."),
    layers: str | None = typer.Option(
        None, "--layers", help="Comma-separated linear layer counts (default: each "
        "variant's)."),
    color_hidden: int | None = typer.Option(
        None, "--color-hidden", help="Hidden width of the colour decoder (as slam run)."),
    color_layers: int | None = typer.Option(
        None, "--color-layers", help="Linear layers of the colour decoder (as slam run)."),
    variants: str | None = typer.Option(
        None, "--variants", help="Instead of the grid, an explicit list run in order: "
        "DECODER[:hN][:lN][:chN][:clN][:sN] items (hidden width, layers, colour width, "
        "colour layers, seeds), e.g. relu:s3,swish-selu-mish-alt,swish-selu-mish:h64:l6."),
    seeds: int = typer.Option(3, "--seeds", help="Seeds per variant (0 .. N-1)."),
    preset: str | None = PRESET,
    workers: int | None = typer.Option(
        None, "--workers", help="Parallel runs (default: half the cores; 1 on a GPU). "
        "Each gets cores / workers torch threads."),
    backend: str = typer.Option(BACKENDS[0], "--backend", help=f"{BACKENDS[0]} (worker "
                                f"processes) or {BACKENDS[1]} (needs the optional extra "
                                "`ray`)."),
    ray_address: str | None = typer.Option(
        None, "--ray-address", help="Ray cluster to use (ray://HOST:PORT or auto; default: "
        "RAY_ADDRESS or a local instance)."),
    device: str = DEVICE,
    sets: list[str] | None = SETS,
    eval_points: int | None = typer.Option(
        None, "--eval-points", help="Points sampled per mesh (eval.samples)."),
    eval_views: int | None = typer.Option(
        None, "--eval-views", help="Depth L1 views (eval.n_views)."),
    report_only: bool = typer.Option(
        False, "--report-only", help="Run nothing: rewrite the report from the runs "
        "finished so far (missing ones marked); safe while the sweep runs elsewhere."),
) -> None:
    """Decoder ablation: run, mesh and evaluate every decoder x hidden x layers x seed
    (or each --variants item; resumable), then write the table (report.md, report.csv)
    and charts."""
    from slamcore.workflows.run.inputs import default_sequence
    from slamcore.workflows.sweep.sweep import report_sweep

    seq = sequence or default_sequence()
    spec = _spec(seq, out_dir, (decoders, hidden, layers), (color_hidden, color_layers),
                 variants, seeds, preset, workers or 0, backend, ray_address, device,
                 list(sets or []), eval_points, eval_views)
    if report_only:
        report = report_sweep(spec)
        out.print(_table(list(report.rows)))
        print_written(list(report.written))
        return
    _report(_drive(spec))
