"""Small building blocks: MLPs, Kaiming initialisation from an explicit generator, twin critic."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn


def mlp(in_dim: int, out_dim: int, hidden: Sequence[int]) -> nn.Sequential:
    """Linear layers with ReLU between them; the last layer is linear."""
    layers: list[nn.Module] = []
    last = in_dim
    for width in hidden:
        layers += [nn.Linear(last, width), nn.ReLU()]
        last = width
    layers.append(nn.Linear(last, out_dim))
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
