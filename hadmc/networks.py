"""HaDMC's latent actor: TD3's actor with a second tanh head (z of size kappa1, x of size kappa2)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from baselines.common.networks import linear, mlp


class LatentActor(nn.Module):
    """s -> (z, x), both in [-1, 1], returned concatenated ``[z, x]`` (what the critic sees)."""

    def __init__(self, obs_dim: int, z_dim: int, x_dim: int, hidden: Sequence[int]) -> None:
        super().__init__()
        self.z_dim, self.x_dim = z_dim, x_dim
        self.trunk = nn.Sequential(*mlp(obs_dim, hidden[-1], hidden[:-1]), nn.ReLU())
        self.z_head = linear(hidden[-1], z_dim)
        self.x_head = linear(hidden[-1], x_dim)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        h = self.trunk(obs)
        return torch.tanh(torch.cat([self.z_head(h), self.x_head(h)], dim=-1))
