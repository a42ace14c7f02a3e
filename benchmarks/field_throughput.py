"""Field forward + backward throughput on the CPU, every available hash-grid backend side by side.

Replica defaults: hash grid 16 levels x 2 features, 2^16 table, one-blob 16 bins, SDF and
colour decoders (hidden 32, 2 layers, ReLU); 65,536 random points in a 6 m bound; gradients to
all parameters and to the points. Prints points/s per backend, the cpp/torch ratio and the share
of time spent in the encodings vs the MLPs. Target (issue 3): cpp >= 1M points/s, >= 6x torch.

    python -m benchmarks.field_throughput [--threads 2] [--points 65536] [--repeats 5] [--bf16]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch

from slamcore.config.sections import Backend, EncodingConfig, FieldConfig
from slamcore.field.backend_cpp import cpp_available
from slamcore.field.backend_tcnn import importable as tcnn_importable
from slamcore.field.field import SceneField

BOUNDS = torch.tensor([[-3.0, -3.0, -1.5], [3.0, 3.0, 1.5]])


@dataclass(frozen=True)
class Timing:
    """Best seconds per iteration of the whole field, of the encodings and of the MLPs."""

    backend: str
    total_s: float
    encoding_s: float
    mlp_s: float
    cpu_s: float  # process CPU seconds of the best whole-field iteration (all threads)


def best_time(step: Callable[[], None], repeats: int, warmup: int = 2) -> tuple[float, float]:
    """(wall, CPU) seconds of the fastest of `repeats` runs after `warmup` (the machine is
    shared: the best run is the one least disturbed)."""
    for _ in range(warmup):
        step()
    times = []
    for _ in range(repeats):
        start, cpu = time.perf_counter(), time.process_time()
        step()
        times.append((time.perf_counter() - start, time.process_time() - cpu))
    return min(times)


def measure(backend: Backend, cfg: FieldConfig, points: torch.Tensor, device: torch.device,
            repeats: int) -> Timing:
    cfg = dataclasses.replace(cfg, encoding=dataclasses.replace(cfg.encoding, backend=backend))
    gen = torch.Generator().manual_seed(0)
    field = SceneField(cfg, BOUNDS, generator=gen).to(device)
    pts = points.to(device).requires_grad_(True)

    def whole() -> None:
        field.zero_grad(set_to_none=True)
        pts.grad = None
        sample = field.query(pts)
        (sample.sdf.sum() + sample.color.sum()).backward()

    def encodings() -> None:
        field._encode(pts).both.sum().backward()  # what query() runs (fused when cpp)

    n_grid = field.grid.out_dim
    enc = field._encode(pts).both.detach()

    def mlps() -> None:
        x = enc.clone().requires_grad_(True)
        with field._mlp_context(x):  # the same autocast the field uses
            head = field.sdf_net(x)
            rgb = field.color_net(torch.cat((x[:, n_grid:], head[:, 1:]), -1))
        (head[:, 0].float().sum() + torch.sigmoid(rgb.float()).sum()).backward()

    total, cpu = best_time(whole, repeats)
    return Timing(backend, total, best_time(encodings, repeats)[0], best_time(mlps, repeats)[0],
                  cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--points", type=int, default=65536)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--bf16", action="store_true", help="also time bf16 autocast MLPs")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    cfg = FieldConfig(encoding=EncodingConfig())
    gen = torch.Generator().manual_seed(1)
    points = BOUNDS[0] + torch.rand(args.points, 3, generator=gen) * (BOUNDS[1] - BOUNDS[0])
    cpu = torch.device("cpu")
    runs: list[tuple[Backend, torch.device, bool]] = [("torch", cpu, False)]
    if cpp_available():
        runs.append(("cpp", cpu, False))
        if args.bf16:
            runs.append(("cpp", cpu, True))
    if tcnn_importable():
        runs.append(("tcnn", torch.device(torch.accelerator.current_accelerator() or "cpu"), False))
    print(f"{args.points} points, {args.threads} threads, hash grid {cfg.encoding.n_levels} levels x "
          f"2^{cfg.encoding.log2_table_size} + one-blob {cfg.encoding.oneblob_bins}, SDF and colour "
          f"MLPs (hidden 32, 2 layers); forward + backward to parameters and points; best of "
          f"{args.repeats}")
    print(f"{'backend':10s} {'points/s':>12s} {'ms/iter':>9s} {'CPU ms':>8s} {'encoding':>9s} "
          f"{'MLPs':>7s}")
    results = {}
    for backend, device, bf16 in runs:
        t = measure(backend, dataclasses.replace(cfg, mlp_bf16=bf16), points, device, args.repeats)
        name = backend + ("+bf16" if bf16 else "")
        results[name] = t
        share = t.encoding_s / (t.encoding_s + t.mlp_s)
        print(f"{name:10s} {args.points / t.total_s:12,.0f} {t.total_s * 1e3:9.1f} "
              f"{t.cpu_s * 1e3:8.1f} {share:8.0%} {1 - share:7.0%}")
    if "cpp" in results:
        ratio = results["torch"].total_s / results["cpp"].total_s
        rate = args.points / results["cpp"].total_s
        print(f"cpp/torch: {ratio:.1f}x; target cpp >= 1,000,000 points/s "
              f"({'met' if rate >= 1e6 else 'NOT met'}) and >= 6x torch "
              f"({'met' if ratio >= 6 else 'NOT met'})")


if __name__ == "__main__":
    main()
