"""HaDMC's action decoder: an embedding table for a_dis and an adversarial autoencoder for a_con.

Inference (docs/hadmc.md explains each choice):

- a_dis = argmin_i ||z - tanh(q[i])|| over the joint actions the env's mask allows;
- a_con = decoder(h) with h = low + (x + 1) / 2 (high - low): the policy's x in [-1, 1]^kappa2
  is mapped onto the box of per-dimension percentiles of the codes the encoder produced on
  the pre-training data (the paper's a_con = decoder(encoder(x)) does not type-check);
- HaDMC-AAE has no AAE: a_con = x (one element).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from baselines.common.networks import mlp


class EmbeddingTable(nn.Module):
    """2m learnable rows of size kappa1; row i, squashed by tanh, stands for joint action i."""

    def __init__(self, num_actions: int, dim: int, generator: torch.Generator) -> None:
        super().__init__()
        # The paper: zero-centred Gaussian with std 1, clipped to [-1, 1] by value.
        self.weight = nn.Parameter(torch.randn(num_actions, dim, generator=generator).clamp_(-1.0, 1.0))

    def forward(self, a_dis: torch.Tensor) -> torch.Tensor:
        """a_emb = tanh(q[a_dis]): the embedding lives where z lives, in [-1, 1]^kappa1."""
        return torch.tanh(self.weight[a_dis])

    def codes(self) -> torch.Tensor:
        return torch.tanh(self.weight)


def nearest_action(z: np.ndarray, codes: np.ndarray, mask: np.ndarray | None) -> int:
    """argmin_i ||z - codes[i]|| over the rows ``mask`` allows (all rows if it allows none)."""
    dist = ((codes - z) ** 2).sum(axis=1)
    if mask is not None and mask.any():
        dist = np.where(mask.astype(bool), dist, np.inf)
    return int(np.argmin(dist))


def nearest_actions(z: np.ndarray, codes: np.ndarray, masks: np.ndarray | None) -> np.ndarray:
    """``nearest_action`` for a batch: (B, kappa1) z and (B, 2m) masks -> (B,) int64."""
    dist = ((codes[None, :, :] - z[:, None, :]) ** 2).sum(axis=2)
    if masks is not None:
        allowed = masks.astype(bool)
        allowed |= ~allowed.any(axis=1, keepdims=True)  # a row that allows none: every action
        dist = np.where(allowed, dist, np.inf)
    return np.argmin(dist, axis=1)


class AdversarialAutoencoder(nn.Module):
    """Encoder [a_emb, a_con] -> h (kappa2), decoder h -> (a_emb_hat, a_con_hat), discriminator.

    The discriminator scores (h, condition) with a logit: 1 = drawn from the N(0, 1) prior.
    ``cond_dim`` is kappa1 + obs_dim when it is conditioned on (a_emb, s) (HaDMC), 0 otherwise
    (HaDMC-ML).
    """

    def __init__(self, kappa1: int, kappa2: int, hidden: tuple[int, ...], cond_dim: int) -> None:
        super().__init__()
        self.kappa1, self.kappa2, self.cond_dim = kappa1, kappa2, cond_dim
        self.encoder = mlp(kappa1 + 1, kappa2, hidden)
        self.decoder = mlp(kappa2, kappa1 + 1, hidden)
        self.discriminator = mlp(kappa2 + cond_dim, 1, hidden)

    def encode(self, a_emb: torch.Tensor, a_con: torch.Tensor) -> torch.Tensor:
        return self.encoder(torch.cat([a_emb, a_con], dim=-1))

    def decode(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.decoder(h)
        return out[..., : self.kappa1], out[..., self.kappa1 :]

    def discriminate(self, h: torch.Tensor, cond: torch.Tensor | None) -> torch.Tensor:
        return self.discriminator(h if cond is None else torch.cat([h, cond], dim=-1))


class ActionDecoder(nn.Module):
    """Maps the latent actions (z, x) to (a_dis, u), u in [-1, 1] the normalised time."""

    def __init__(
        self,
        num_actions: int,
        kappa1: int,
        kappa2: int,
        hidden: tuple[int, ...],
        cond_dim: int,
        use_aae: bool,
        generator: torch.Generator,
    ) -> None:
        super().__init__()
        self.table = EmbeddingTable(num_actions, kappa1, generator)
        self.aae = AdversarialAutoencoder(kappa1, kappa2, hidden, cond_dim) if use_aae else None
        self.register_buffer("latent_low", -torch.ones(kappa2))
        self.register_buffer("latent_high", torch.ones(kappa2))
        self._codes_np: np.ndarray | None = None

    def refresh_cache(self) -> None:
        """Cache tanh(q) as numpy for per-step decoding; call after the table changes."""
        self._codes_np = self.table.codes().detach().cpu().numpy().astype(np.float64)

    def codes_np(self) -> np.ndarray:
        """tanh(q), cached as numpy (float64)."""
        if self._codes_np is None:
            self.refresh_cache()
        return self._codes_np  # type: ignore[return-value]

    def set_latent_bounds(self, codes: torch.Tensor, percentile: float) -> None:
        """Per-dimension [p, 100 - p] percentiles of the encoder's codes: the region x maps onto."""
        q = torch.tensor(
            [percentile / 100.0, 1.0 - percentile / 100.0], dtype=codes.dtype, device=codes.device
        )
        bounds = torch.quantile(codes, q, dim=0)
        self.latent_low.copy_(bounds[0])
        self.latent_high.copy_(torch.maximum(bounds[1], bounds[0] + 1e-6))

    def x_to_code(self, x: torch.Tensor) -> torch.Tensor:
        return self.latent_low + (x + 1.0) * 0.5 * (self.latent_high - self.latent_low)

    @torch.no_grad()
    def latent_of(self, a_dis: int, u: float) -> np.ndarray:
        """A latent [z, x] that stands for the joint action (a_dis, u): z = tanh(q[a_dis]) and x the
        encoder's code of (a_emb, u) in the box x maps onto (clipped to it); u itself without an AAE."""
        z = self.codes_np()[a_dis].astype(np.float32)
        if self.aae is None:
            return np.concatenate([z, np.array([u], dtype=np.float32)])
        device = self.latent_low.device
        emb = self.table(torch.tensor([a_dis], device=device))
        h = self.aae.encode(emb, torch.tensor([[u]], dtype=torch.float32, device=device))[0]
        x = 2.0 * (h - self.latent_low) / (self.latent_high - self.latent_low) - 1.0
        return np.concatenate([z, x.clamp(-1.0, 1.0).cpu().numpy().astype(np.float32)])

    def continuous(self, x: torch.Tensor) -> torch.Tensor:
        """u for a batch of x (B, kappa2) -> (B,), clipped to [-1, 1]."""
        if self.aae is None:
            return x[..., 0].clamp(-1.0, 1.0)
        return self.aae.decode(self.x_to_code(x))[1][..., 0].clamp(-1.0, 1.0)

    def discrete(self, z: torch.Tensor) -> torch.Tensor:
        """a_dis for a batch of z (B, kappa1), unmasked (the latent study uses this)."""
        return torch.cdist(z, self.table.codes()).argmin(dim=-1)

    @torch.no_grad()
    def decode_one(self, latent: np.ndarray, mask: np.ndarray | None, z_dim: int) -> tuple[int, float]:
        """(a_dis, u) for one latent [z, x]; a_dis restricted by the env's joint mask."""
        a_dis = nearest_action(latent[:z_dim].astype(np.float64), self.codes_np(), mask)
        x = torch.as_tensor(latent[z_dim:], dtype=torch.float32, device=self.latent_low.device).unsqueeze(0)
        return a_dis, float(self.continuous(x)[0])

    @torch.no_grad()
    def decode_batch(
        self, latent: np.ndarray, masks: np.ndarray | None, z_dim: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """``decode_one`` for (B, kappa1 + x_dim) latents: (B,) a_dis and (B,) u, one forward pass."""
        a_dis = nearest_actions(latent[:, :z_dim].astype(np.float64), self.codes_np(), masks)
        x = torch.as_tensor(latent[:, z_dim:], dtype=torch.float32, device=self.latent_low.device)
        return a_dis, self.continuous(x).cpu().numpy()
