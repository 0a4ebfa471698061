"""Small building blocks: MLPs, Kaiming initialisation from an explicit generator, twin critic."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

NARROW = 16
"""Layers with at most this many outputs are ``NarrowLinear``."""


class _OneThreadWeightGrad(torch.autograd.Function):
    """``F.linear``, whose backward computes the weight's gradient on one thread; otherwise the
    gradients of autograd's own linear backward, the same bits."""

    @staticmethod
    def forward(ctx: Any, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        ctx.save_for_backward(x, weight)
        return F.linear(x, weight, bias)

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        x, weight = ctx.saved_tensors
        grad_x = grad.mm(weight) if ctx.needs_input_grad[0] else None
        grad_weight = None
        if ctx.needs_input_grad[1]:
            threads = torch.get_num_threads()
            torch.set_num_threads(1)
            try:
                grad_weight = grad.t().mm(x)
            finally:
                torch.set_num_threads(threads)
        return grad_x, grad_weight, grad.sum(0) if ctx.needs_input_grad[2] else None


class NarrowLinear(nn.Linear):
    """``nn.Linear`` whose result does not depend on torch's thread count.

    For a layer with few outputs (5-11 at every batch and width tried) MKL splits the weight
    gradient's inner dimension, the batch, across threads, which changes the order of its sums:
    two threads would train a run that differs from one thread's in the last bits, and so
    diverges. This layer computes that one product on one thread (the rest of the update still uses
    them all), so a run on N threads repeats the one-thread run bit for bit."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        needs_grad = torch.is_grad_enabled() and (x.requires_grad or self.weight.requires_grad)
        if x.dim() != 2 or self.bias is None or not needs_grad:  # acting: no backward to make
            return F.linear(x, self.weight, self.bias)
        return _OneThreadWeightGrad.apply(x, self.weight, self.bias)


def linear(in_dim: int, out_dim: int) -> nn.Linear:
    """A linear layer: ``NarrowLinear`` up to ``NARROW`` outputs, else ``nn.Linear``."""
    return NarrowLinear(in_dim, out_dim) if out_dim <= NARROW else nn.Linear(in_dim, out_dim)


def mlp(in_dim: int, out_dim: int, hidden: Sequence[int]) -> nn.Sequential:
    """Linear layers (``linear``) with ReLU between them; the last layer is linear."""
    layers: list[nn.Module] = []
    last = in_dim
    for width in hidden:
        layers += [linear(last, width), nn.ReLU()]
        last = width
    layers.append(linear(last, out_dim))
    return nn.Sequential(*layers)


def kaiming_init(module: nn.Module, generator: torch.Generator) -> None:
    """He (Kaiming) uniform weights for every ``nn.Linear`` (ReLU gain), zero biases.

    The generator is explicit so that network initialisation does not read torch's global RNG.
    """
    for layer in module.modules():
        if isinstance(layer, nn.Linear):
            nn.init.kaiming_uniform_(layer.weight, nonlinearity="relu", generator=generator)
            nn.init.zeros_(layer.bias)


class TwinCritic(nn.Module):
    """Two independent Q(s, a) networks (TD3's clipped double-Q)."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: Sequence[int]) -> None:
        super().__init__()
        self.q1 = mlp(obs_dim + action_dim, 1, hidden)
        self.q2 = mlp(obs_dim + action_dim, 1, hidden)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        sa = torch.cat([obs, action], dim=-1)
        return self.q1(sa), self.q2(sa)

    def q1_value(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q1 only: what the actor ascends (as in TD3)."""
        return self.q1(torch.cat([obs, action], dim=-1))
