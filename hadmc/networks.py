"""HaDMC's latent actor: TD3's actor with a second tanh head (z of size kappa1, x of size kappa2)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from baselines.common.networks import TwinCritic, mlp
from hadmc.features import DecisionFeatures


class LatentActor(nn.Module):
    """s -> (z, x), both in [-1, 1], returned concatenated ``[z, x]`` (what the critic sees).

    With ``features`` the trunk reads ``features(s)`` (``hadmc.features``) instead of s."""

    def __init__(
        self,
        obs_dim: int,
        z_dim: int,
        x_dim: int,
        hidden: Sequence[int],
        features: DecisionFeatures | None = None,
    ) -> None:
        super().__init__()
        self.z_dim, self.x_dim = z_dim, x_dim
        self.features = features if features is not None else nn.Identity()
        in_dim = features.out_dim if features is not None else obs_dim
        self.trunk = nn.Sequential(*mlp(in_dim, hidden[-1], hidden[:-1]), nn.ReLU())
        self.z_head = nn.Linear(hidden[-1], z_dim)
        self.x_head = nn.Linear(hidden[-1], x_dim)

    def pre_tanh(self, obs: torch.Tensor) -> torch.Tensor:
        """The heads' outputs before tanh, ``[z, x]`` (what ``TD3Hyperparameters.pretanh_penalty``
        keeps out of tanh's flat tails)."""
        h = self.trunk(self.features(obs))
        return torch.cat([self.z_head(h), self.x_head(h)], dim=-1)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.pre_tanh(obs))


class FeatureTwinCritic(TwinCritic):
    """TD3's twin critic on ``features(s)`` (``hadmc.features``) instead of s."""

    def __init__(self, features: DecisionFeatures, action_dim: int, hidden: Sequence[int]) -> None:
        super().__init__(features.out_dim, action_dim, hidden)
        self.features = features

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return super().forward(self.features(obs), action)

    def q1_value(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return super().q1_value(self.features(obs), action)
