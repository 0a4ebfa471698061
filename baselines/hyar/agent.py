"""HyAR's agent: latent TD3 (the shared core) + representation training and relabelling.

Replay rows store ``[v, k, u]``: v in [-1, 1]^(embed_dim + latent_dim) is the actor's
(noisy) output, k the joint discrete action and u the normalised time actually executed.

- Latent-range constraint (LSC): v maps affinely onto the [p, 100 - p] percentile box of the
  embeddings and encoded latents of recent replay data, recomputed after each
  representation update, so the actor only proposes latents the decoder has seen.
- Decoding: k = the nearest embedding to e (among masked-allowed actions), u = decoder(z,
  s, e_k).
- Representation-shift relabelling (RSC): for each sampled row, under the *current*
  representation, e is replaced by e_k if it no longer decodes to k, and z by the encoder's
  mean for (u, s, e_k) if that predicts s' - s better than the stored z.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from baselines.common.networks import TwinCritic, kaiming_init, mlp
from baselines.common.replay import ReplayBuffer
from baselines.common.seeding import Generators
from baselines.common.td3 import TD3, TD3Hyperparameters
from baselines.common.time_map import TimeMap
from baselines.hyar.config import HyARConfig
from baselines.hyar.representation import HybridActionVAE


class LatentActor(torch.nn.Module):
    """s -> v in [-1, 1]^(embed_dim + latent_dim)."""

    def __init__(self, obs_dim: int, out_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.net = mlp(obs_dim, out_dim, hidden)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(obs))


class HyARAgent:
    """What ``OffPolicyLoop`` drives: explore, greedy, update."""

    def __init__(
        self, cfg: HyARConfig, obs_dim: int, times: TimeMap, gens: Generators, device: torch.device
    ) -> None:
        self.cfg, self.times, self.gens, self.device = cfg, times, gens, device
        self.num_actions = 2 * times.m
        self.store_dim = cfg.action_dim + 2
        actor = LatentActor(obs_dim, cfg.action_dim, cfg.hidden)
        critic = TwinCritic(obs_dim, cfg.action_dim, cfg.hidden)
        kaiming_init(actor, gens.torch)
        kaiming_init(critic, gens.torch)
        hp = TD3Hyperparameters(
            cfg.actor_lr,
            cfg.critic_lr,
            cfg.gamma,
            cfg.tau,
            cfg.policy_delay,
            cfg.target_noise,
            cfg.target_noise_clip,
        )
        self.td3 = TD3(actor, critic, hp, gens.torch, device)
        self.vae = HybridActionVAE(
            obs_dim, self.num_actions, cfg.embed_dim, cfg.latent_dim, cfg.vae_hidden, gens.torch
        ).to(device)
        self.vae_opt = torch.optim.Adam(self.vae.parameters(), lr=cfg.vae_lr)
        self.low = -torch.ones(cfg.action_dim, device=device)
        self.high = torch.ones(cfg.action_dim, device=device)
        self.pretrained = False
        self.updates = 0
        self.last: dict[str, float] = {}

    # ------------------------------------------------------------------ latent <-> hybrid action
    def to_latent(self, v: torch.Tensor) -> torch.Tensor:
        return self.low + (v + 1.0) * 0.5 * (self.high - self.low)

    def to_unit(self, latent: torch.Tensor) -> torch.Tensor:
        return (2.0 * (latent - self.low) / (self.high - self.low) - 1.0).clamp(-1.0, 1.0)

    @torch.no_grad()
    def decode(self, obs: np.ndarray, v: np.ndarray, mask: np.ndarray | None) -> tuple[int, float]:
        """(k, u) of one latent output v for state ``obs``."""
        lat = self.to_latent(torch.as_tensor(v, dtype=torch.float32, device=self.device))
        e, z = lat[: self.cfg.embed_dim], lat[self.cfg.embed_dim :]
        dist = ((self.vae.codes() - e) ** 2).sum(-1)
        if mask is not None and np.any(mask):
            dist = torch.where(
                torch.as_tensor(np.asarray(mask, dtype=bool), device=self.device), dist, torch.inf
            )
        k = int(dist.argmin())
        s = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        u, _ = self.vae.decode(s[None], self.vae.codes()[k][None], z[None])
        return k, float(u[0, 0])

    @torch.no_grad()
    def _actor(self, obs: np.ndarray) -> np.ndarray:
        return (
            self.td3.actor(torch.as_tensor(obs, dtype=torch.float32, device=self.device)[None])[0]
            .cpu()
            .numpy()
        )

    def explore(self, obs: np.ndarray, mask: np.ndarray) -> tuple[tuple[int, np.ndarray], np.ndarray]:
        rng = self.gens.numpy
        if not self.pretrained:  # warm-up: uniform over the allowed joint actions, u uniform
            allowed = np.flatnonzero(mask) if np.any(mask) else np.arange(self.num_actions)
            k, u = int(rng.choice(allowed)), float(rng.uniform(-1.0, 1.0))
            v = np.zeros(self.cfg.action_dim, dtype=np.float32)  # relabelled once a representation exists
        else:
            v = self._actor(obs) + rng.normal(0.0, self.cfg.exploration_noise, self.cfg.action_dim)
            v = np.clip(v, -1.0, 1.0).astype(np.float32)
            k, u = self.decode(obs, v, mask)
        stored = np.concatenate([v, [k, u]]).astype(np.float32)
        return (k, np.array([self.times.to_time(k, u)], dtype=np.float32)), stored

    @torch.no_grad()
    def decode_batch(
        self, obs: np.ndarray, v: np.ndarray, masks: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``decode`` for B states and latent outputs: (B,) k and (B,) u, one forward pass."""
        lat = self.to_latent(torch.as_tensor(v, dtype=torch.float32, device=self.device))
        e, z = lat[:, : self.cfg.embed_dim], lat[:, self.cfg.embed_dim :]
        codes = self.vae.codes()
        dist = ((codes[None, :, :] - e[:, None, :]) ** 2).sum(-1)
        if masks is not None:
            allowed = torch.as_tensor(np.asarray(masks, dtype=bool), device=self.device)
            allowed = allowed | ~allowed.any(dim=1, keepdim=True)  # a row that allows none: every action
            dist = torch.where(allowed, dist, torch.inf)
        k = dist.argmin(dim=1)
        s = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        u, _ = self.vae.decode(s, codes[k], z)
        return k.cpu().numpy(), u[:, 0].cpu().numpy()

    def explore_batch(
        self, obs: np.ndarray, masks: np.ndarray
    ) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
        """``explore`` in B envs at once (the vector env): ((B,) k, (B, 1) times), (B, store_dim) rows."""
        rng, b = self.gens.numpy, len(obs)
        if not self.pretrained:  # warm-up: uniform over each env's allowed joint actions, u uniform
            allowed = np.asarray(masks, dtype=bool)
            allowed |= ~allowed.any(axis=1, keepdims=True)
            counts = allowed.sum(axis=1)
            pick = np.minimum((rng.random(b) * counts).astype(np.int64), counts - 1)
            k = (np.cumsum(allowed, axis=1) > pick[:, None]).argmax(axis=1)  # the pick-th allowed one
            u = rng.uniform(-1.0, 1.0, size=b)
            v = np.zeros((b, self.cfg.action_dim), dtype=np.float32)
        else:
            v = self._actors(obs) + rng.normal(0.0, self.cfg.exploration_noise, (b, self.cfg.action_dim))
            v = np.clip(v, -1.0, 1.0).astype(np.float32)
            k, u = self.decode_batch(obs, v, masks)
        stored = np.concatenate([v, k[:, None], np.asarray(u, dtype=np.float64)[:, None]], axis=1)
        times = self.times.to_times(k, u).astype(np.float32)[:, None]
        return (k.astype(np.int64), times), stored.astype(np.float32)

    @torch.no_grad()
    def _actors(self, obs: np.ndarray) -> np.ndarray:
        return self.td3.actor(torch.as_tensor(obs, dtype=torch.float32, device=self.device)).cpu().numpy()

    def greedy(self, obs: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
        k, u = self.decode(obs, self._actor(obs), mask)
        return k, np.array([self.times.to_time(k, u)], dtype=np.float32)

    # ------------------------------------------------------------------ representation
    def _split(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        d = self.cfg.action_dim
        a = batch["action"]
        return a[:, :d], a[:, d].long(), a[:, d + 1 : d + 2]

    def train_representation(self, replay: ReplayBuffer, steps: int) -> dict[str, float]:
        out: dict[str, float] = {}
        for _ in range(steps):
            batch = replay.sample(self.cfg.vae_batch_size, self.gens.numpy, self.device)
            _, k, u = self._split(batch)
            loss, out = self.vae.loss(
                batch["obs"],
                k,
                u,
                batch["next_obs"],
                self.cfg.kl_weight,
                self.cfg.dyn_weight,
                self.gens.torch,
            )
            self.vae_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.vae_opt.step()
        self._fit_bounds(replay)
        return out

    @torch.no_grad()
    def _fit_bounds(self, replay: ReplayBuffer) -> None:
        """LSC: per-dimension [p, 100 - p] percentiles of e_k and of the encoder's z on replay data."""
        batch = replay.sample(min(self.cfg.bounds_samples, len(replay)), self.gens.numpy, self.device)
        _, k, u = self._split(batch)
        e = self.vae.embed(k)
        z, _ = self.vae.encode(batch["obs"], e, u)
        lat = torch.cat([e, z], dim=-1)
        p = self.cfg.latent_percentile / 100.0
        q = torch.quantile(lat, torch.tensor([p, 1.0 - p], device=self.device), dim=0)
        self.low.copy_(q[0])
        self.high.copy_(torch.maximum(q[1], q[0] + 1e-3))

    @torch.no_grad()
    def relabel(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """RSC: the sampled latent actions re-expressed in the current representation (as v)."""
        v, k, u = self._split(batch)
        s, ds = batch["obs"], batch["next_obs"] - batch["obs"]
        lat = self.to_latent(v)
        e, z = lat[:, : self.cfg.embed_dim], lat[:, self.cfg.embed_dim :]
        codes = self.vae.codes()
        e_k = codes[k]
        bad_e = torch.cdist(e, codes).argmin(-1) != k
        z_enc, _ = self.vae.encode(s, e_k, u)
        err_stored = ((self.vae.decode(s, e_k, z)[1] - ds) ** 2).mean(-1)
        err_enc = ((self.vae.decode(s, e_k, z_enc)[1] - ds) ** 2).mean(-1)
        bad_z = err_stored > err_enc
        new = torch.cat([torch.where(bad_e[:, None], e_k, e), torch.where(bad_z[:, None], z_enc, z)], dim=-1)
        rates = {
            "charts/relabel_discrete_rate": float(bad_e.float().mean()),
            "charts/relabel_continuous_rate": float(bad_z.float().mean()),
        }
        return self.to_unit(new), rates

    # ------------------------------------------------------------------ policy
    def update(self, replay: ReplayBuffer) -> dict[str, float]:
        if not self.pretrained:
            self.last = self.train_representation(replay, self.cfg.pretrain_steps)
            self.pretrained = True
        elif self.updates > 0 and self.updates % self.cfg.repr_every == 0:
            self.last = self.train_representation(replay, self.cfg.repr_steps)
        self.updates += 1
        batch = replay.sample(self.cfg.batch_size, self.gens.numpy, self.device)
        v, rates = self.relabel(batch)
        losses = self.td3.update({**batch, "action": v})
        return {**losses, **self.last, **rates}

    def state_dict(self) -> dict[str, Any]:
        return {
            "td3": self.td3.state_dict(),
            "vae": self.vae.state_dict(),
            "vae_opt": self.vae_opt.state_dict(),
            "low": self.low.clone(),
            "high": self.high.clone(),
            "pretrained": self.pretrained,
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.td3.load_state_dict(state["td3"])
        self.vae.load_state_dict(state["vae"])
        self.vae_opt.load_state_dict(state["vae_opt"])
        self.low.copy_(state["low"])
        self.high.copy_(state["high"])
        self.pretrained = bool(state["pretrained"])
        self.updates = int(state["updates"])
