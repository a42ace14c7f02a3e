"""`slam demo`: the main job on the bundled sample sequence: run, mesh, evaluate."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from slamcore.config import SlamConfig
from slamcore.workflows.evaluate.evaluate import EvalReport, evaluate_run
from slamcore.workflows.mesh import MeshResult, mesh_run
from slamcore.workflows.progress import ProgressCallback, no_progress
from slamcore.workflows.run.slam import SlamJob, SlamSummary, run_job


@dataclass(frozen=True)
class DemoResult:
    summary: SlamSummary
    mesh: MeshResult
    report: EvalReport


def demo(sequence: Path, run_dir: Path, cfg: SlamConfig, views: int,
         progress: ProgressCallback = no_progress) -> DemoResult:
    """Track and map `sequence`, extract the mesh and evaluate both against ground truth
    (depth L1 over `views` virtual views). An existing run folder is resumed."""
    summary = run_job(SlamJob(sequence, run_dir, cfg, "slam"), progress)
    mesh = mesh_run(run_dir, cfg.mesh.voxel_size, device_name=cfg.system.device)
    report = evaluate_run(run_dir, replace(cfg.eval, n_views=views), progress=progress)
    return DemoResult(summary, mesh, report)
