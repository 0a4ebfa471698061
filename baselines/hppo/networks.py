"""HPPO's networks: an actor with a masked categorical head over the 2m joint discrete actions
and a Gaussian head with one time parameter per joint action (the parameterised action space
of Fan et al.), and one critic V(s) shared by both heads."""

from __future__ import annotations

import torch
from torch import nn
from torch.distributions import Categorical, Normal

from baselines.common.networks import kaiming_init, mlp


class HybridActor(nn.Module):
    """s -> (masked logits over K joint actions, K Gaussian means in u-space, K log stds)."""

    def __init__(
        self,
        obs_dim: int,
        num_actions: int,
        hidden: tuple[int, ...],
        init_log_std: float,
        generator: torch.Generator,
    ) -> None:
        super().__init__()
        self.num_actions = num_actions
        self.trunk = (
            mlp(obs_dim, hidden[-1], hidden[:-1]) if len(hidden) > 1 else nn.Linear(obs_dim, hidden[0])
        )
        self.logits = nn.Linear(hidden[-1], num_actions)
        self.means = nn.Linear(hidden[-1], num_actions)
        self.log_std = nn.Parameter(torch.full((num_actions,), float(init_log_std)))
        kaiming_init(self, generator)
        with torch.no_grad():  # small output layers: near-uniform choice, means near 0 (PPO practice)
            self.logits.weight.mul_(0.01)
            self.means.weight.mul_(0.01)

    def forward(self, obs: torch.Tensor, mask: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        h = torch.relu(self.trunk(obs))
        logits = self.logits(h)
        if mask is not None:
            logits = torch.where(
                mask.any(dim=-1, keepdim=True) & ~mask, torch.finfo(logits.dtype).min, logits
            )
        return logits, self.means(h)

    def distributions(self, obs: torch.Tensor, mask: torch.Tensor | None) -> tuple[Categorical, Normal]:
        logits, means = self(obs, mask)
        return Categorical(logits=logits), Normal(means, self.log_std.exp().expand_as(means))


class Critic(nn.Module):
    """V(s), shared by the discrete and the continuous head."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...], generator: torch.Generator) -> None:
        super().__init__()
        self.v = mlp(obs_dim, 1, hidden)
        kaiming_init(self, generator)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.v(obs).squeeze(-1)
