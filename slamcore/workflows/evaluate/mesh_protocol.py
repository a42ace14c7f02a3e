"""The contract of a mesh evaluation protocol: one object per protocol (own.py: the project's
own; coslam.py: Co-SLAM's), made and validated once from the `EvalConfig` by
`protocols.mesh_protocol`, with one entry point, `evaluate`.

Convention: meshes in metres; poses c2w.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from slamcore.config import EvalConfig
from slamcore.eval.coslam_depth import CoslamDepthResult
from slamcore.eval.depth import DepthResult
from slamcore.eval.protocol import ProtocolRecord
from slamcore.eval.reconstruction import ReconstructionResult
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.utils.runtime import Timer
from slamcore.workflows.evaluate.cull_ahead import CullAhead
from slamcore.workflows.evaluate.inputs import CullCameras
from slamcore.workflows.progress import Phases, no_progress


@dataclass(frozen=True)
class MeshInputs:
    """What a protocol evaluates: the two meshes read and checked, their names (paths, for
    messages), the cameras that saw the scene (None: a bare mesh), how the reconstruction was
    extracted (for the record), hints naming the data (the sequence's source format, the GT
    mesh path: Co-SLAM's view box under "auto"), and the evaluation's output folder."""

    rec: TriangleMesh
    gt: TriangleMesh
    names: tuple[str, str]
    cameras: CullCameras | None
    extraction: str
    hints: tuple[str, ...] = ()
    out_dir: Path = Path(".")
    timer: Timer = field(default_factory=Timer)  # each phase is timed into it
    phases: Phases = field(default_factory=lambda: Phases(no_progress, 0))
    gt_ahead: CullAhead | None = None  # culling `gt` with `cameras` in a second process


@dataclass(frozen=True)
class MeshOutcome:
    """What a protocol measured, the reconstruction as aligned and the ground truth as culled
    (for the error plot), the record of how, and the files it wrote."""

    reconstruction: ReconstructionResult
    depth: DepthResult | CoslamDepthResult | None
    aligned_rec: TriangleMesh
    culled_gt: TriangleMesh
    record: ProtocolRecord
    written: tuple[Path, ...] = ()


class MeshProtocol(Protocol):
    """A mesh evaluation protocol. `name` is its `eval.protocol` value; `phases` the progress
    phases `evaluate` starts; `needs_cameras` whether a bare mesh (no cameras) loses part of
    what it measures (said in the report's notes)."""

    @property
    def name(self) -> str: ...

    @property
    def cfg(self) -> EvalConfig: ...

    @property
    def phases(self) -> int: ...

    @property
    def needs_cameras(self) -> bool: ...

    def evaluate(self, inputs: MeshInputs) -> MeshOutcome:
        """Accuracy, completion, ratio and Depth L1 of `inputs.rec` against `inputs.gt`."""
        ...

    def cull_ahead(self, gt_path: Path | None, cameras: CullCameras | None
                   ) -> AbstractContextManager[CullAhead | None]:
        """A second process culling the ground truth while the caller goes on, where the
        protocol and the work make it pay; else a context giving None."""
        ...
