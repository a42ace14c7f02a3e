"""Adam, the same arithmetic as `torch.optim.Adam` on the CPU (its single-tensor path: no
amsgrad, L2 weight decay added to the gradient), without `torch.optim`.

Why not `torch.optim.Adam`: its first use imports `torch._dynamo`, nearly as long as
importing torch itself, in every `slam run`'s start-up (docs/design.md "Design notes"), for a
compiler this project never calls. The updates are bit-identical to torch's on the CPU, and the
state dict has torch's layout, so run folders written with either resume with the other
(tests/slam/test_adam.py checks both against `torch.optim.Adam`).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import torch
from torch import Tensor

#: What a parameter group may set; anything else is refused (a typo would be ignored).
GROUP_KEYS = ("params", "lr", "betas", "eps", "weight_decay")


class Adam:
    """`groups`: dicts with "params" and optionally "lr", "betas", "eps", "weight_decay"
    (the constructor's values otherwise). `param_groups[i]["lr"]` may be changed between
    steps (learning-rate schedules)."""

    def __init__(self, groups: Iterable[dict[str, Any]], lr: float = 1e-3,
                 betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8,
                 weight_decay: float = 0.0) -> None:
        defaults = {"lr": lr, "betas": betas, "eps": eps, "weight_decay": weight_decay}
        self.param_groups: list[dict[str, Any]] = []
        for group in groups:
            unknown = set(group) - set(GROUP_KEYS)
            if unknown:
                raise ValueError(f"unknown Adam group settings: {sorted(unknown)}")
            self.param_groups.append({**defaults, **group, "params": list(group["params"])})
        self.state: dict[Tensor, dict[str, Tensor]] = {}

    def _params(self) -> list[Tensor]:
        return [p for group in self.param_groups for p in group["params"]]

    def zero_grad(self, set_to_none: bool = True) -> None:
        for p in self._params():
            if p.grad is None:
                continue
            if set_to_none:
                p.grad = None
            else:
                p.grad.detach_().zero_()

    @torch.no_grad()
    def step(self) -> None:
        """One update of every parameter that has a gradient."""
        for group in self.param_groups:
            beta1, beta2 = group["betas"]
            for p in group["params"]:
                if p.grad is not None:
                    self._update(p, p.grad, group, beta1, beta2)

    def _update(self, p: Tensor, grad: Tensor, group: dict[str, Any], beta1: float,
                beta2: float) -> None:
        state = self.state.get(p)
        if state is None:
            state = self.state[p] = {"step": torch.tensor(0.0, dtype=torch.float32),
                                     "exp_avg": torch.zeros_like(p),
                                     "exp_avg_sq": torch.zeros_like(p)}
        state["step"] += 1
        if group["weight_decay"] != 0:
            grad = grad.add(p, alpha=group["weight_decay"])
        exp_avg, exp_avg_sq = state["exp_avg"], state["exp_avg_sq"]
        exp_avg.lerp_(grad, 1 - beta1)
        exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
        step = state["step"].item()
        step_size = group["lr"] / (1 - beta1**step)
        denom = (exp_avg_sq.sqrt() / (1 - beta2**step) ** 0.5).add_(group["eps"])
        p.addcdiv_(exp_avg, denom, value=-step_size)

    def state_dict(self) -> dict[str, Any]:
        """torch.optim's layout: parameters by their index across the groups."""
        index = {id(p): i for i, p in enumerate(self._params())}
        groups, start = [], 0
        for group in self.param_groups:
            n = len(group["params"])
            groups.append({**{k: v for k, v in group.items() if k != "params"},
                           "params": list(range(start, start + n))})
            start += n
        state = {index[id(p)]: dict(s) for p, s in self.state.items()}
        return {"state": state, "param_groups": groups}

    def load_state_dict(self, saved: dict[str, Any]) -> None:
        """A state dict of this class or of `torch.optim.Adam` over the same parameters."""
        groups = saved["param_groups"]
        if [len(g["params"]) for g in groups] != [len(g["params"]) for g in self.param_groups]:
            raise ValueError("the saved optimiser state has other parameter groups")
        params = self._params()
        for group, old in zip(self.param_groups, groups):
            group.update({k: old[k] for k in GROUP_KEYS[1:] if k in old})
            group["betas"] = tuple(group["betas"])
        self.state = {}
        for i, s in saved["state"].items():
            p = params[int(i)]
            self.state[p] = {"step": s["step"].detach().to("cpu", torch.float32).clone(),
                             "exp_avg": s["exp_avg"].detach().to(p.device, p.dtype).clone(),
                             "exp_avg_sq": s["exp_avg_sq"].detach().to(p.device,
                                                                       p.dtype).clone()}
