"""HaDMC's latent actor: TD3's actor with a second tanh head (z of size kappa1, x of size kappa2)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from baselines.common.networks import TwinCritic, linear, mlp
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
        self.z_head = linear(hidden[-1], z_dim)
        self.x_head = linear(hidden[-1], x_dim)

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


class RowFeatureTwinCritic(FeatureTwinCritic):
    """``HaDMCConfig.row_features``: the twin critic on [features(s), g(s, z)], where g gathers the
    per-point features of the row z stands for, softly: g = sum_i w_i(z) f_i(s), w = softmax(-||z -
    code_i||^2 / temperature) over the table's 2m (fixed) codes, f_i = [row i's point's features,
    row i's a] (row i = m a + k, SPEC 7). Differentiable in z, so the actor's gradient says which
    neighbouring row is worth more, read from the rows' own features."""

    def __init__(
        self,
        features: DecisionFeatures,
        codes: torch.Tensor,
        action_dim: int,
        hidden: Sequence[int],
        temperature: float,
    ) -> None:
        TwinCritic.__init__(self, features.out_dim + features.point_size + 1, action_dim, hidden)
        self.features = features
        self.temperature = temperature
        self.register_buffer("codes", codes.detach().clone())
        m = codes.shape[0] // 2
        self.register_buffer("drone_a", (torch.arange(2 * m) >= m).to(codes.dtype).unsqueeze(1))

    def row_weights(self, z: torch.Tensor) -> torch.Tensor:
        """(B, kappa1) -> (B, 2m): each row's weight in g."""
        distance = (z.unsqueeze(1) - self.codes).pow(2).sum(dim=-1)
        return torch.softmax(-distance / self.temperature, dim=1)

    def state_input(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        f = self.features(obs)
        points = self.features.per_point(f)  # (B, m, P)
        rows = torch.cat([points.repeat(1, 2, 1), self.drone_a.expand(len(f), -1, -1)], dim=2)
        w = self.row_weights(action[:, : self.codes.shape[1]])
        return torch.cat([f, torch.einsum("br,brp->bp", w, rows)], dim=1)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return TwinCritic.forward(self, self.state_input(obs, action), action)

    def q1_value(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return TwinCritic.q1_value(self, self.state_input(obs, action), action)
