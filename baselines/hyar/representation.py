"""HyAR's hybrid action representation.

- Embedding table: one learnable row per joint discrete action k; e_k = tanh(row k), so
  embeddings live in [-1, 1]^embed_dim where the actor's output lives.
- Conditional VAE for the continuous parameter u in [-1, 1] (the normalised time):
  encoder q(z | u, s, e_k), decoder p(u | z, s, e_k).
- Dynamics head on the decoder's features: predicts s' - s, so that latents with similar
  effects on the environment lie close together (HyAR's "dynamics predictive" training).

Loss = ||u_hat - u||^2 + kl_weight KL(q || N(0, I)) + dyn_weight ||ds_hat - (s' - s)||^2.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from baselines.common.networks import kaiming_init, mlp

LOG_STD_RANGE = (-6.0, 2.0)
"""The encoder's log std is clamped to this range (numerical safety)."""


class HybridActionVAE(nn.Module):
    """Embedding table + conditional VAE + dynamics head."""

    def __init__(
        self,
        obs_dim: int,
        num_actions: int,
        embed_dim: int,
        latent_dim: int,
        hidden: tuple[int, ...],
        generator: torch.Generator,
    ) -> None:
        super().__init__()
        self.obs_dim, self.embed_dim, self.latent_dim = obs_dim, embed_dim, latent_dim
        self.table = nn.Parameter(torch.empty(num_actions, embed_dim))
        self.encoder = mlp(obs_dim + embed_dim + 1, 2 * latent_dim, hidden)
        self.decoder = mlp(obs_dim + embed_dim + latent_dim, hidden[-1], hidden[:-1])
        self.u_head = nn.Linear(hidden[-1], 1)
        self.dyn_head = nn.Linear(hidden[-1], obs_dim)
        kaiming_init(self, generator)
        with torch.no_grad():
            self.table.uniform_(-1.0, 1.0, generator=generator)

    def codes(self) -> torch.Tensor:
        """All embeddings, (K, embed_dim)."""
        return torch.tanh(self.table)

    def embed(self, k: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.table[k])

    def encode(self, s: torch.Tensor, e: torch.Tensor, u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean, log std) of q(z | u, s, e)."""
        out = self.encoder(torch.cat([s, e, u], dim=-1))
        mean, log_std = out[..., : self.latent_dim], out[..., self.latent_dim :]
        return mean, log_std.clamp(*LOG_STD_RANGE)

    def decode(self, s: torch.Tensor, e: torch.Tensor, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(u_hat in [-1, 1], predicted s' - s)."""
        h = torch.relu(self.decoder(torch.cat([s, e, z], dim=-1)))
        return torch.tanh(self.u_head(h)), self.dyn_head(h)

    def loss(
        self,
        s: torch.Tensor,
        k: torch.Tensor,
        u: torch.Tensor,
        s_next: torch.Tensor,
        kl_weight: float,
        dyn_weight: float,
        generator: torch.Generator,
    ) -> tuple[torch.Tensor, dict[str, float]]:
        e = self.embed(k)
        mean, log_std = self.encode(s, e, u)
        eps = torch.randn(mean.shape, generator=generator).to(mean.device)
        z = mean + log_std.exp() * eps
        u_hat, ds_hat = self.decode(s, e, z)
        recon = F.mse_loss(u_hat, u)
        dyn = F.mse_loss(ds_hat, s_next - s)
        kl = (-0.5 * (1 + 2 * log_std - mean.pow(2) - (2 * log_std).exp())).sum(-1).mean()
        total = recon + kl_weight * kl + dyn_weight * dyn
        return total, {
            "losses/vae_recon": float(recon.detach()),
            "losses/vae_dynamics": float(dyn.detach()),
            "losses/vae_kl": float(kl.detach()),
            "losses/vae_total": float(total.detach()),
        }
