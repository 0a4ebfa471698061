"""Pre-training the action decoder (Algorithm 1, first two phases).

R_pi is filled by a uniform random policy over the valid joint actions (the paper's action
space already restricts the charger to C_k, which is the env's mask) with u uniform in
[-1, 1]. Each step then takes a mini-batch and, in the paper's order, (1) minimises L1
over encoder + decoder (+ the table, with mutual learning), (2) L2 over the discriminator,
(3) L3 over the encoder only.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch

from baselines.common.time_map import TimeMap
from drone_charger_marl.joint import JointEnv
from hadmc.config import HaDMCConfig
from hadmc.decoder import ActionDecoder
from hadmc.losses import discriminator_loss, encoder_adversarial_loss, reconstruction_loss


@dataclasses.dataclass
class PretrainData:
    """R_pi: states, joint discrete actions and normalised times of random transitions.

    Rewards and next states are kept out: no decoder loss reads them.
    """

    obs: np.ndarray
    a_dis: np.ndarray
    u: np.ndarray

    def __len__(self) -> int:
        return len(self.a_dis)


def collect_random_transitions(env: JointEnv, size: int, rng: np.random.Generator, seed: int) -> PretrainData:
    """``size`` transitions of the uniform random policy on ``env`` (deployments drawn per episode)."""
    ranges = TimeMap.from_params(env.m, env.parallel.deployments[0].params)
    obs_buf = np.zeros((size, env.observation_space.shape[0]), dtype=np.float32)
    a_buf = np.zeros(size, dtype=np.int64)
    u_buf = np.zeros(size, dtype=np.float32)
    obs, info = env.reset(seed=seed)
    for i in range(size):
        valid = np.flatnonzero(info["action_mask"])
        a_dis = int(rng.choice(valid)) if valid.size else int(rng.integers(2 * env.m))
        u = float(rng.uniform(-1.0, 1.0))
        obs_buf[i], a_buf[i], u_buf[i] = obs, a_dis, u
        obs, _, term, trunc, info = env.step((a_dis, np.array([ranges.to_time(a_dis, u)], dtype=np.float32)))
        if term or trunc:
            obs, info = env.reset()
    return PretrainData(obs_buf, a_buf, u_buf)


class DecoderTrainer:
    """Optimisers and one training step of the table and the AAE."""

    def __init__(
        self, decoder: ActionDecoder, cfg: HaDMCConfig, generator: torch.Generator, device: torch.device
    ):
        if decoder.aae is None:
            raise ValueError("DecoderTrainer needs an AAE (HaDMC-AAE has nothing to pre-train).")
        self.decoder, self.cfg, self.generator, self.device = decoder, cfg, generator, device
        aae = decoder.aae
        recon_params = list(aae.encoder.parameters()) + list(aae.decoder.parameters())
        if cfg.mutual_learning:
            recon_params += list(decoder.table.parameters())
        self.recon_opt = torch.optim.Adam(recon_params, lr=cfg.decoder_lr, fused=True)
        self.disc_opt = torch.optim.Adam(aae.discriminator.parameters(), lr=cfg.decoder_lr, fused=True)
        self.adv_opt = torch.optim.Adam(aae.encoder.parameters(), lr=cfg.decoder_lr, fused=True)
        self.steps = 0

    def step(self, obs: torch.Tensor, a_dis: torch.Tensor, u: torch.Tensor) -> dict[str, float]:
        aae, table, cfg = self.decoder.aae, self.decoder.table, self.cfg
        if aae is None:  # pragma: no cover (checked in __init__)
            raise RuntimeError("no AAE")
        con = u.unsqueeze(-1)
        emb = table(a_dis)
        if not cfg.mutual_learning:
            emb = emb.detach()
        # (1) reconstruction: encoder, decoder (and the table through both a_emb's, with mutual learning).
        emb_hat, con_hat = aae.decode(aae.encode(emb, con))
        l1 = reconstruction_loss(emb_hat, emb, con_hat, con, cfg.alpha1)
        self.recon_opt.zero_grad(set_to_none=True)
        l1.backward()
        self.recon_opt.step()
        # (2) regularisation, discriminator: codes of the (updated) encoder vs. prior samples.
        emb = table(a_dis).detach()
        cond = torch.cat([emb, obs], dim=-1) if cfg.mutual_learning else None
        h = aae.encode(emb, con)
        prior = torch.randn(h.shape, generator=self.generator).to(self.device)
        l2 = discriminator_loss(aae.discriminate(h.detach(), cond), aae.discriminate(prior, cond), cfg.alpha2)
        self.disc_opt.zero_grad(set_to_none=True)
        l2.backward()
        self.disc_opt.step()
        # (3) regularisation, encoder: fool the discriminator (only the encoder's optimiser steps).
        l3 = encoder_adversarial_loss(aae.discriminate(h, cond))
        self.adv_opt.zero_grad(set_to_none=True)
        l3.backward()
        self.adv_opt.step()
        self.steps += 1
        return {
            "losses/decoder_l1": l1.item(),
            "losses/decoder_l2": l2.item(),
            "losses/decoder_l3": l3.item(),
        }

    def fit(
        self, data: PretrainData, steps: int, rng: np.random.Generator, log: Any = None
    ) -> dict[str, float]:
        """``steps`` mini-batch steps on ``data``; ``log(step, scalars)`` every 100 steps. Last losses."""
        obs = torch.from_numpy(data.obs).to(self.device)
        a_dis = torch.from_numpy(data.a_dis).to(self.device)
        u = torch.from_numpy(data.u).to(self.device)
        losses: dict[str, float] = {}
        for _ in range(steps):
            idx = torch.from_numpy(rng.integers(0, len(data), size=self.cfg.pretrain_batch_size)).to(
                self.device
            )
            losses = self.step(obs[idx], a_dis[idx], u[idx])
            if log is not None and (self.steps % 100 == 0 or self.steps == steps):
                log(self.steps, losses)
        return losses

    @torch.no_grad()
    def fix_latent_bounds(self, data: PretrainData, max_rows: int = 20_000) -> None:
        """Set the box x maps onto from the encoder's codes of (up to ``max_rows``) R_pi rows."""
        aae = self.decoder.aae
        if aae is None:  # pragma: no cover
            raise RuntimeError("no AAE")
        n = min(len(data), max_rows)
        emb = self.decoder.table(torch.from_numpy(data.a_dis[:n]).to(self.device))
        con = torch.from_numpy(data.u[:n]).to(self.device).unsqueeze(-1)
        self.decoder.set_latent_bounds(aae.encode(emb, con), self.cfg.latent_percentile)
        self.decoder.refresh_cache()
