"""Culling the ground-truth mesh in a second process while this one goes on with the rest of
an evaluation (rendering the run's views, culling the reconstruction).

Culling is single-threaded numpy for the most part, and a ground-truth mesh made of a few
large triangles becomes hundreds of thousands of small ones when it is split for culling
(`eval.cull_max_edge`): on the bundled sample it is the longest phase of `slam eval RUN`.
The child reads the mesh file itself and runs the very same `cull_mesh`, so the result is
the one this process would compute (a test holds the two equal). It is used only where it
pays (`worth_culling_ahead`: two cores or more, and a mesh whose split takes seconds), and
never from a daemonic process (a sweep's worker), which may not start children.
"""

from __future__ import annotations

import multiprocessing as mp
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from types import TracebackType

import numpy as np
from numpy.typing import NDArray

from slamcore.config import EvalConfig
from slamcore.errors import EvaluationError
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.cull import cull_mesh, subsample_cameras
from slamcore.mesh.faces import longest_edges_squared

#: Vertex tests (vertices after splitting x cameras) from which culling takes about a second
#: on one core and a second process pays for its start (about 1 s, overlapped).
MIN_WORK = 5_000_000


@dataclass(frozen=True)
class CullJob:
    """What the child needs: the mesh file, the cameras and the culling settings."""

    mesh_path: Path
    poses: NDArray[np.float64]
    intrinsics: Intrinsics
    cfg: EvalConfig

    def run(self, mesh: TriangleMesh) -> TriangleMesh:
        cfg = self.cfg
        return cull_mesh(mesh, self.poses, self.intrinsics, cfg.cull, None, cfg.cull_max_depth,
                         cfg.cull_tolerance, cfg.cull_max_cameras, cfg.cull_max_edge)


def split_faces_estimate(mesh: TriangleMesh, max_edge: float) -> float:
    """About how many faces splitting every triangle to edges of at most `max_edge` gives
    (each split quarters a face: (longest edge / max_edge)^2 per face, at least 1)."""
    if max_edge <= 0:
        return float(len(mesh.faces))
    longest_sq = longest_edges_squared(mesh.vertices, mesh.faces)
    return float(np.maximum(1.0, longest_sq / max_edge**2).sum())


def worth_culling_ahead(mesh: TriangleMesh, n_cameras: int, cfg: EvalConfig, cores: int,
                        min_work: float = MIN_WORK) -> bool:
    """Whether to cull `mesh` in a second process: culling on, two cores or more, this
    process free to start children, and at least `min_work` vertex tests."""
    if cfg.cull == "none" or cores < 2 or mp.current_process().daemon:
        return False
    cams = len(subsample_cameras(n_cameras, cfg.cull_max_cameras))
    return split_faces_estimate(mesh, cfg.cull_max_edge) / 2 * cams >= min_work


def _child(job: CullJob, conn: Connection) -> None:
    from threadpoolctl import threadpool_limits

    from slamcore.formats.ply import read_ply

    try:
        with threadpool_limits(limits=1, user_api="blas"):
            conn.send(("ok", job.run(read_ply(job.mesh_path))))
    except Exception as exc:  # noqa: BLE001 - handed to the parent, which raises it
        conn.send(("error", exc))
    finally:
        conn.close()


class CullAhead:
    """A child process culling `job`'s mesh from the moment this is made; `result()` waits
    for it. Use as a context manager: leaving it stops a child still running."""

    def __init__(self, job: CullJob) -> None:
        ctx = mp.get_context("spawn")
        self._recv, send = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_child, args=(job, send), daemon=True)
        self._proc.start()
        send.close()

    def result(self) -> TriangleMesh:
        try:
            status, payload = self._recv.recv()
        except EOFError:
            raise EvaluationError("the process culling the ground-truth mesh ended without "
                                  f"a result (exit code {self._proc.exitcode})") from None
        finally:
            self.close()
        if status == "error":
            raise payload
        return payload

    def close(self) -> None:
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join()
        self._recv.close()

    def __enter__(self) -> CullAhead:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
