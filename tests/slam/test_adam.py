"""slamcore.slam.adam.Adam against torch.optim.Adam: the same updates to the bit on the
CPU, and state dicts that each loads from the other (run folders of either resume)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from slamcore.slam.adam import Adam


def _params(seed: int) -> list[torch.nn.Parameter]:
    g = torch.Generator().manual_seed(seed)
    return [torch.nn.Parameter(torch.randn(shape, generator=g)) for shape in ((50, 4), (7,), (3, 3))]


def _groups(params: list[torch.nn.Parameter]) -> list[dict[str, object]]:
    """Co-SLAM's map optimiser's shape: a grid group with tiny eps, a decoder group with
    weight decay, and a group of its own learning rate."""
    return [{"params": params[:1], "lr": 1e-2, "weight_decay": 0.0, "eps": 1e-15},
            {"params": params[1:2], "lr": 1e-2, "weight_decay": 1e-6},
            {"params": params[2:], "lr": 3e-3}]


def _loss(params: list[torch.nn.Parameter], step: int) -> torch.Tensor:
    terms = [(p.sin() * (k + 1)).square().mean() for k, p in enumerate(params)]
    if step % 3 == 2:  # a step where one parameter gets no gradient at all
        terms = terms[:2]
    return sum(terms, torch.zeros(()))


def _run(opt: torch.optim.Adam | Adam, params: list[torch.nn.Parameter], steps: range) -> None:
    for step in steps:
        opt.zero_grad(set_to_none=True)
        _loss(params, step).backward()
        if step == 5:  # a schedule changes the rates
            for group in opt.param_groups:
                group["lr"] *= 0.5
        opt.step()


@pytest.mark.slow
def test_the_updates_are_torch_adams_to_the_bit() -> None:
    ours, theirs = _params(0), _params(0)
    _run(Adam(_groups(ours), betas=(0.9, 0.99)), ours, range(20))
    _run(torch.optim.Adam(_groups(theirs), betas=(0.9, 0.99)), theirs, range(20))
    assert all(torch.equal(a, b) for a, b in zip(ours, theirs))


@pytest.mark.parametrize("direction", ["torch-to-ours", "ours-to-torch"])
def test_a_state_dict_resumes_in_the_other(direction: str) -> None:
    first, second = ((torch.optim.Adam, Adam) if direction == "torch-to-ours"
                     else (Adam, torch.optim.Adam))
    resumed, reference = _params(1), _params(1)
    opt = first(_groups(resumed), betas=(0.9, 0.99))
    _run(opt, resumed, range(8))
    state = opt.state_dict()
    again = second(_groups(resumed), betas=(0.9, 0.99))
    again.load_state_dict(state)
    _run(again, resumed, range(8, 16))
    _run(torch.optim.Adam(_groups(reference), betas=(0.9, 0.99)), reference, range(16))
    assert all(torch.equal(a, b) for a, b in zip(resumed, reference))


def test_an_unknown_group_setting_is_refused() -> None:
    with pytest.raises(ValueError, match="amsgrad"):
        Adam([{"params": _params(2), "amsgrad": True}])


@pytest.mark.slow
def test_a_slam_job_never_imports_torch_dynamo(tiny_sequence: Path, tmp_path: Path) -> None:
    code = ("import sys; from pathlib import Path; from slamcore.config import build_config; "
            "from slamcore.workflows.run.slam import SlamJob, run_job; "
            f"run_job(SlamJob(Path({str(tiny_sequence)!r}), Path({str(tmp_path / 'run')!r}), "
            "build_config('tiny', overrides=['mapping.final_iterations=2']), 'slam', "
            "stop_after=3)); print('torch._dynamo' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, check=True).stdout.split()
    assert out[-1] == "False"
