"""HaDMC's action decoder: an embedding table for a_dis and an adversarial autoencoder for a_con.

Inference (docs/hadmc.md explains each choice):

- a_dis = argmin_i ||z - tanh(q[i])|| over the joint actions the env's mask allows;
- a_con = decoder(h) with h = low + (x + 1) / 2 (high - low): the policy's x in [-1, 1]^kappa2
  is mapped onto the box of per-dimension percentiles of the codes the encoder produced on
  the pre-training data (the paper's a_con = decoder(encoder(x)) does not type-check);
- HaDMC-AAE has no AAE: a_con = x (one element).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from baselines.common.networks import mlp
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.observation import CP_SIZE, charging_points_start

POSITION_ATOL = 1e-6
"""Two normalised positions within this distance (per coordinate) are the same point."""


class EmbeddingTable(nn.Module):
    """2m learnable rows of size kappa1; row i, squashed by tanh, stands for joint action i."""

    def __init__(self, num_actions: int, dim: int, generator: torch.Generator, code: str = "random") -> None:
        super().__init__()
        # The paper: zero-centred Gaussian with std 1, clipped to [-1, 1] by value.
        weight = torch.randn(num_actions, dim, generator=generator).clamp_(-1.0, 1.0)
        # drawn either way, so that the networks built after the table get the same init
        self.weight = nn.Parameter(weight if code == "random" else table_rows(code, num_actions, dim))

    def forward(self, a_dis: torch.Tensor) -> torch.Tensor:
        """a_emb = tanh(q[a_dis]): the embedding lives where z lives, in [-1, 1]^kappa1."""
        return torch.tanh(self.weight[a_dis])

    def codes(self) -> torch.Tensor:
        return torch.tanh(self.weight)


def table_rows(code: str, num_actions: int, dim: int) -> torch.Tensor:
    """The rows q of a ``table_code`` other than "random"; row m a + k codes (a, c_k).

    Coordinate 0 is the drone's a (q = -1 charge, +1 observe). The charger's c_k is
    - ``binary``: the ceil(log2 m) binary digits of k on the next coordinates (q = +-1: bit set or not);
    - ``circle``: a point on the next two, tanh(q) = tanh(1) (sin, cos) of 2 pi (k - 1) / (m - 1)
      for k >= 1 and 0 for the depot (k = 0): clockwise from 12 o'clock, as the charging points are
      around the depot once ``canonical_order`` ranks them so.
    The other coordinates are 0. +-1 is the random init's clip bound, so codes reach +-0.76. Each
    agent's choice is then a direction of z of its own, which the networks can read and write
    linearly (random rows scatter the 2m joint actions with no structure)."""
    m = num_actions // 2
    need = 1 + (max(1, math.ceil(math.log2(m))) if code == "binary" else 2)
    if need > dim:
        raise ConfigError(
            f"kappa1 ({dim}) must be >= {need} for table_code {code!r} with m = {m} charging points "
            f"(1 coordinate for the drone's a, {need - 1} for the charger's c_k)."
        )
    bound = math.tanh(1.0)
    rows = torch.zeros(num_actions, dim, dtype=torch.float64)
    for i in range(num_actions):
        a, k = divmod(i, m)
        rows[i, 0] = 1.0 if a else -1.0
        if code == "binary":
            for b in range(need - 1):
                rows[i, 1 + b] = 1.0 if (k >> b) & 1 else -1.0
        elif k > 0:
            theta = 2 * math.pi * (k - 1) / (m - 1)
            rows[i, 1] = math.atanh(bound * math.sin(theta))
            rows[i, 2] = math.atanh(bound * math.cos(theta))
    return rows.float()


def nearest_action(z: np.ndarray, codes: np.ndarray, mask: np.ndarray | None) -> int:
    """argmin_i ||z - codes[i]|| over the rows ``mask`` allows (all rows if it allows none)."""
    dist = ((codes - z) ** 2).sum(axis=1)
    if mask is not None and mask.any():
        dist = np.where(mask.astype(bool), dist, np.inf)
    return int(np.argmin(dist))


def charging_point_here(obs: np.ndarray, m: int) -> np.ndarray:
    """Boolean mask over the m charging points: the one the drone stands at (if any), read from
    ``obs`` (the drone's x/A, y/A first, the charging points' x/A, y/A last)."""
    cp0 = charging_points_start(obs.shape[0], m)
    cps = obs[cp0 : cp0 + CP_SIZE * m].reshape(m, CP_SIZE)[:, :2]
    return np.all(np.abs(cps - obs[:2]) <= POSITION_ATOL, axis=1)


def forbid_idle_rendezvous(obs: np.ndarray, mask: np.ndarray | None, m: int) -> np.ndarray | None:
    """The joint mask without "charge at the charging point where the drone already is".

    The drone only stands at a charging point after a charge there, and charging there again is the
    same as having charged longer the first time (the charger is there, so they meet at once, and
    tau~ has the same cap (e - e_k) / gamma_c): no schedule is lost, while the learner can no longer
    stall by "charging" in place (0 time, or a full battery) until the episode is truncated. A
    learner choice (``HaDMCConfig.mask_idle_rendezvous``), read from the observation alone (the
    drone's x/A, y/A first, the charging points' x/A, y/A last; ``drone_charger_marl.observation``).
    If it would leave nothing allowed, ``mask`` is returned unchanged.
    """
    if mask is None:
        return mask
    here = charging_point_here(obs, m)
    if not here.any():
        return mask
    refined = np.array(mask, copy=True)
    refined[:m][here] = 0
    return refined if refined.any() else mask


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
        table_code: str = "random",
    ) -> None:
        super().__init__()
        self.table = EmbeddingTable(num_actions, kappa1, generator, table_code)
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
        assert self._codes_np is not None
        return self._codes_np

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
