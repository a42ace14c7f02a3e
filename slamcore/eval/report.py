"""The evaluation report: `Metrics` -> metrics.json (headline keys + nested detail) and
markdown tables for one run or a comparison of runs (like the thesis' Table 6.1).

Convention: metrics.json holds metres, seconds and percent (completion ratio); the tables
show centimetres as in Co-SLAM's papers.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from slamcore.config.sections import COSLAM_PROTOCOL, OWN_PROTOCOL
from slamcore.errors import FormatError
from slamcore.eval.coslam_depth import CoslamDepthResult
from slamcore.eval.depth import DepthResult
from slamcore.eval.loops import LoopStats
from slamcore.eval.protocol import ProtocolRecord
from slamcore.eval.reconstruction import ReconstructionResult
from slamcore.eval.timing import TimingResult
from slamcore.eval.trajectory import AteResult, ErrorStats, RpeResult
from slamcore.eval.views import ViewResult
from slamcore.formats.jsonfile import read_json_object
from slamcore.utils.atomic import atomic_write_text
from slamcore.utils.runtime import Timer

#: (key, column title, factor from the stored unit to the shown one, lower is better)
COLUMNS: tuple[tuple[str, str, float, bool], ...] = (
    ("accuracy_m", "Acc. [cm]", 100.0, True),
    ("completion_m", "Comp. [cm]", 100.0, True),
    ("completion_ratio", "Comp. ratio [%]", 1.0, False),
    ("depth_l1_m", "Depth L1 [cm]", 100.0, True),
    ("ate_rmse_m", "ATE RMSE [cm]", 100.0, True),
    ("duration_s", "Duration [s]", 1.0, True),
    ("fps", "FPS", 1.0, False),
)

#: View-synthesis headline keys (eval.views), shown in one run's table only: the comparison
#: and sweep tables keep the thesis' columns.
VIEW_COLUMNS: tuple[tuple[str, str, float, bool], ...] = (
    ("psnr_db", "PSNR [dB]", 1.0, False),
    ("ssim", "SSIM", 1.0, False),
    ("holdout_psnr_db", "Held-out PSNR [dB]", 1.0, False),
)


@dataclass(frozen=True)
class Headline:
    """The flat metrics.json keys (DESIGN.md section 1b); None where not computable."""

    ate_rmse_m: float | None = None
    accuracy_m: float | None = None
    #: The ground truth's accuracy against itself at the same sample count (the floor).
    accuracy_floor_m: float | None = None
    completion_m: float | None = None
    completion_ratio: float | None = None
    depth_l1_m: float | None = None
    fps: float | None = None
    duration_s: float | None = None
    psnr_db: float | None = None  # view synthesis on the training frames (eval.views)
    ssim: float | None = None
    holdout_psnr_db: float | None = None  # on the frames held out of mapping

    def present(self) -> dict[str, float]:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}

    @staticmethod
    def from_json(data: dict[str, Any]) -> Headline:
        keys = {f.name for f in dataclasses.fields(Headline)}
        return Headline(**{k: float(v) for k, v in data.items() if k in keys and v is not None})


@dataclass(frozen=True)
class Metrics:
    """Everything one evaluation measured."""

    label: str = ""
    ate: AteResult | None = None
    rpe_frames: RpeResult | None = None
    rpe_metres: RpeResult | None = None
    reconstruction: ReconstructionResult | None = None
    depth: DepthResult | CoslamDepthResult | None = None
    timing: TimingResult | None = None
    protocol: ProtocolRecord | None = None
    notes: tuple[str, ...] = ()  # what the reader must know (no culling possible, no mesh...)
    timer: Timer | None = None  # seconds per evaluation phase (wall and CPU)
    loops: LoopStats | None = None
    views: tuple[ViewResult, ...] = ()

    def view(self, split: str) -> ViewResult | None:
        return next((v for v in self.views if v.split == split), None)

    def headline(self) -> Headline:
        rec, t = self.reconstruction, self.timing
        train, held = self.view("train"), self.view("holdout")
        return Headline(
            ate_rmse_m=self.ate.rmse if self.ate else None,
            accuracy_m=rec.accuracy_m if rec else None,
            accuracy_floor_m=rec.accuracy_floor_m if rec else None,
            completion_m=rec.completion_m if rec else None,
            completion_ratio=rec.completion_ratio if rec else None,
            depth_l1_m=self.depth.depth_l1_m if self.depth else None,
            fps=t.fps if t else None, duration_s=t.duration_s if t else None,
            psnr_db=train.psnr_db if train else None, ssim=train.ssim if train else None,
            holdout_psnr_db=held.psnr_db if held else None,
        )


def _ate_detail(ate: AteResult) -> dict[str, Any]:
    return {"stats_m": dataclasses.asdict(ate.stats), "with_scale": ate.with_scale,
            "alignment": ate.alignment.matrix().tolist(), "scale": ate.alignment.scale}


def _rpe_detail(rpe: RpeResult) -> dict[str, Any]:
    return {"delta": rpe.delta, "unit": rpe.unit,
            "translation_m": dataclasses.asdict(rpe.translation),
            "rotation_deg": dataclasses.asdict(rpe.rotation_deg)}


def metrics_dict(m: Metrics) -> dict[str, Any]:
    """The JSON content: headline keys at the top, then `label` and `detail`."""
    detail: dict[str, Any] = {}
    if m.ate:
        detail["ate"] = _ate_detail(m.ate)
    for name, rpe in (("rpe_frames", m.rpe_frames), ("rpe_metres", m.rpe_metres)):
        if rpe:
            detail[name] = _rpe_detail(rpe)
    for name, part in (("reconstruction", m.reconstruction), ("depth", m.depth)):
        if part:
            detail[name] = dataclasses.asdict(part)
    if m.timing:
        detail["timing"] = {**dataclasses.asdict(m.timing), "fps": m.timing.fps}
    if m.views:
        detail["views"] = [dataclasses.asdict(v) for v in m.views]
    if m.loops:
        detail["loops"] = dataclasses.asdict(m.loops)
    if m.timer and m.timer.totals:
        detail["eval_phases"] = {k: {"wall_s": round(v, 3), "cpu_s": round(m.timer.cpu[k], 3)}
                                 for k, v in m.timer.totals.items()}
    head: dict[str, Any] = {**m.headline().present(), "label": m.label}
    if m.protocol:
        head["protocol"] = {**dataclasses.asdict(m.protocol), "culling_text": m.protocol.culling_text()}
    if m.notes:
        head["notes"] = list(m.notes)
    return {**head, "detail": detail}


def write_metrics(path: Path, m: Metrics) -> Path:
    return atomic_write_text(Path(path), json.dumps(metrics_dict(m), indent=2) + "\n")


def read_headline(path: Path) -> Headline:
    """The headline keys of a metrics.json; raises `FormatError` naming the file."""
    data = read_json_object(path, "metrics file")
    try:
        return Headline.from_json(data)
    except (TypeError, ValueError) as exc:
        raise FormatError(f"metrics file {path}: a metric is not a number ({exc})") from None


def _cell(value: float | None, factor: float) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value * factor:.3f}"


def present_columns(rows: list[Headline]) -> list[tuple[str, str, float, bool]]:
    """The `COLUMNS` that at least one row has a value for."""
    return [c for c in COLUMNS if any(getattr(r, c[0]) is not None for r in rows)]


def markdown_table(labels: list[str], rows: list[Headline]) -> str:
    """One row per run, one column per metric present in any run (best value in bold)."""
    cols = present_columns(rows)
    head = "| run | " + " | ".join(c[1] for c in cols) + " |"
    sep = "|---|" + "---:|" * len(cols)
    best = {key: _best([getattr(r, key) for r in rows], lower) for key, _, _, lower in cols}
    lines = [head, sep]
    for label, row in zip(labels, rows):
        cells = []
        for key, _, factor, _ in cols:
            text = _cell(getattr(row, key), factor)
            value = getattr(row, key)
            bold = len(rows) > 1 and value is not None and value == best[key]
            cells.append(f"**{text}**" if bold else text)
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _best(values: list[float | None], lower: bool) -> float | None:
    real = [v for v in values if v is not None and math.isfinite(v)]
    if not real:
        return None
    return min(real) if lower else max(real)


def detail_table(m: Metrics) -> str:
    """A two-column markdown table of one run's metrics, with the protocol used."""
    lines = ["| metric | value |", "|---|---:|"]
    h = m.headline()
    for key, title, factor, _ in COLUMNS + VIEW_COLUMNS:
        if getattr(h, key) is not None:
            lines.append(f"| {_title(key, title, m)} | {_cell(getattr(h, key), factor)} |")
        if key == "accuracy_m" and h.accuracy_floor_m is not None:
            samples = m.reconstruction.n_points if m.reconstruction else 0
            lines.append(f"| Acc. floor [cm] (GT against itself, {samples:,} samples) | "
                         f"{_cell(h.accuracy_floor_m, 100.0)} |")
    lines += _extra_rows(m)
    lines += _protocol_rows(m)
    return "\n".join(lines) + "\n"


#: What each protocol's Depth L1 measures (never one unexplained label for both).
DEPTH_TITLES: dict[str, str] = {OWN_PROTOCOL: "Depth L1, random views in the GT box [cm]",
                                 COSLAM_PROTOCOL: "Depth L1, Co-SLAM's views of observed GT [cm]"}


def _title(key: str, title: str, m: Metrics) -> str:
    if key == "depth_l1_m" and m.protocol is not None:
        return DEPTH_TITLES.get(m.protocol.protocol, title)
    return title


def _protocol_rows(m: Metrics) -> list[str]:
    rows = []
    if p := m.protocol:
        rows += [f"| protocol | {p.protocol} |", f"| mesh extraction | {p.extraction} |",
                 f"| culling | {p.culling_text()} |", f"| alignment | {p.alignment} |"]
        if p.fixed_gt:
            rows.append(f"| fixed culled ground truth | {p.fixed_gt} |")
    rows += [f"| note | {note} |" for note in m.notes]
    return rows


def _stats_row(title: str, s: ErrorStats, factor: float) -> str:
    return (f"| {title} | {s.mean * factor:.3f} mean / {s.median * factor:.3f} median / "
            f"{s.max * factor:.3f} max |")


def _extra_rows(m: Metrics) -> list[str]:
    rows = []
    if m.ate:
        rows.append(_stats_row("ATE [cm]", m.ate.stats, 100.0))
        rows.append(f"| matched poses | {m.ate.stats.count} |")
    for rpe in (m.rpe_frames, m.rpe_metres):
        if rpe:
            unit = "frame" if rpe.unit == "frames" else "m"
            rows.append(_stats_row(f"RPE trans. [cm] per {rpe.delta:g} {unit}",
                                   rpe.translation, 100.0))
            rows.append(_stats_row(f"RPE rot. [deg] per {rpe.delta:g} {unit}",
                                   rpe.rotation_deg, 1.0))
    if r := m.reconstruction:
        rows.append(f"| F-score [%] @ {100 * r.fscore_threshold_m:g} cm | {r.fscore:.2f} |")
    if d := m.depth:
        rays = (f", 1 ray per {d.stride}x{d.stride} pixels"
                if isinstance(d, DepthResult) and d.stride > 1 else "")
        rows.append(f"| depth L1 views | {d.n_views} of {d.n_drawn} drawn{rays} |")
    if t := m.timing:
        rows.append(f"| device | {t.device} |")
    rows += [_view_row(v) for v in m.views]
    if lp := m.loops:
        rows.append(f"| loops found / verified / accepted | {lp.found} / {lp.verified} / "
                    f"{lp.accepted} |")
        if lp.not_converged:
            rows.append(f"| pose graph not converged | {lp.not_converged} of "
                        f"{lp.optimisations} (odometry poses kept) |")
    return rows


def _view_row(v: ViewResult) -> str:
    lp = f" / LPIPS {v.lpips:.3f}" if v.lpips is not None else ""
    return (f"| views: {v.split} ({len(v.frames)} frames, stride {v.stride}) | PSNR "
            f"{v.psnr_db:.2f} dB / SSIM {v.ssim:.3f} / depth L1 {v.depth_l1_m * 100:.2f} cm"
            f"{lp} |")
