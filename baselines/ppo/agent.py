"""The PPO agent: actor, critic, observation normaliser, one Adam; batched sampling and the update.

Sampling (``sample``) takes a batch of B raw observations and joint masks and returns, per env,
the categorical choice k (Gumbel-max on the masked logits, noise from the run's torch generator),
for the hybrid action a Beta sample u in (0, 1) for k's time parameter (numpy's generator: torch's
Beta sampler takes no generator), both log-probabilities and V(s), all under
``torch.inference_mode``.

The update (``update``) is PPO's clipped surrogate on minibatches of the flattened rollout, with
per-minibatch advantage normalisation, the critic's squared error and an entropy bonus. For the
hybrid action (HPPO, Fan et al.) the discrete and the time head each have their own ratio and
clipped surrogate, both with the same advantage; only the chosen time parameter's Beta enters.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from baselines.ppo.config import PPOConfig
from baselines.ppo.networks import U_EPS, ActionLayout, Actor, Critic, ObsNormalizer, beta


class PPOAgent:
    """Networks, optimiser and the sampling/update rules of one run."""

    def __init__(
        self,
        obs_dim: int,
        layout: ActionLayout,
        cfg: PPOConfig,
        generator: torch.Generator,
        device: torch.device | None = None,
    ) -> None:
        self.cfg, self.layout = cfg, layout
        self.device = torch.device("cpu") if device is None else device
        self.generator = generator  # CPU generator: the same draws on every device
        self.normalizer = ObsNormalizer(obs_dim).to(device)
        self.actor = Actor(obs_dim, layout, cfg.hidden, generator).to(device)
        self.critic = Critic(obs_dim, cfg.hidden, generator).to(device)
        self.opt = torch.optim.Adam(
            [*self.actor.parameters(), *self.critic.parameters()], lr=cfg.lr, eps=1e-5
        )

    # ------------------------------------------------------------------------------ acting
    def _tensors(self, obs: np.ndarray, mask: np.ndarray | None) -> tuple[torch.Tensor, torch.Tensor | None]:
        o = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        if mask is None:
            return o, None
        return o, torch.as_tensor(self.layout.choice_mask(mask), device=self.device)

    @torch.inference_mode()
    def sample(
        self, obs: np.ndarray, joint_mask: np.ndarray, rng: np.random.Generator, update_norm: bool = True
    ) -> dict[str, Any]:
        """Sample actions for (B, obs_dim) raw observations and (B, 2m) joint masks.

        Returns tensors ``obs`` (normalised), ``mask`` (the categorical's, or None), ``k``, ``u``
        (None unless hybrid), ``logp_k``, ``logp_u``, ``value``, and numpy ``k_np`` / ``u_np``."""
        o, mask = self._tensors(obs, joint_mask)
        if update_norm:
            self.normalizer.update(o)
        o = self.normalizer(o)
        logits, alpha, beta_ = self.actor(o, mask)
        gumbel = torch.rand(logits.shape, generator=self.generator).clamp_(min=1e-20)
        k = (logits - gumbel.log().neg().log().to(self.device)).argmax(-1)
        logp_k = logits.log_softmax(-1).gather(1, k[:, None]).squeeze(1)
        out: dict[str, Any] = {"obs": o, "mask": mask, "k": k, "logp_k": logp_k, "value": self.critic(o)}
        out["k_np"] = k.cpu().numpy()
        out["u"], out["logp_u"], out["u_np"] = None, None, None
        if alpha is not None:
            p = self.layout.time_param(k)[:, None]
            a, b = alpha.gather(1, p).squeeze(1), beta_.gather(1, p).squeeze(1)
            u_np = rng.beta(a.double().cpu().numpy(), b.double().cpu().numpy()).clip(U_EPS, 1.0 - U_EPS)
            u = torch.as_tensor(u_np, dtype=torch.float32, device=self.device)
            out["u"], out["u_np"] = u, u_np
            out["logp_u"] = beta(a, b).log_prob(u)
        return out

    @torch.inference_mode()
    def value(self, obs: np.ndarray) -> torch.Tensor:
        """V(s) of raw observations (normalised with the current statistics, which it does not update)."""
        return self.critic(self.normalizer(torch.as_tensor(obs, dtype=torch.float32, device=self.device)))

    @torch.inference_mode()
    def greedy(self, obs: np.ndarray, joint_mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Deterministic actions: the most likely allowed choice, the Beta's mean time; as ``(a_dis, time)``."""
        o, mask = self._tensors(np.atleast_2d(obs), np.atleast_2d(joint_mask))
        logits, alpha, beta_ = self.actor(self.normalizer(o), mask)
        k = logits.argmax(-1)
        u = None
        if alpha is not None:
            p = self.layout.time_param(k)[:, None]
            a, b = alpha.gather(1, p).squeeze(1), beta_.gather(1, p).squeeze(1)
            u = (a / (a + b)).double().cpu().numpy()
        return self.layout.to_env(k.cpu().numpy(), u)

    # ------------------------------------------------------------------------------ learning
    def update(self, batch: dict[str, torch.Tensor], rng: np.random.Generator) -> dict[str, float]:
        """``n_epochs`` passes of minibatches over ``batch`` (flat tensors of the valid samples)."""
        cfg = self.cfg
        n = batch["k"].shape[0]
        sums: dict[str, torch.Tensor] = {}
        steps = 0
        for _ in range(cfg.n_epochs):
            order = torch.as_tensor(rng.permutation(n), device=self.device)
            shuffled = {k: v[order] for k, v in batch.items() if v is not None}  # one gather an epoch
            for start in range(0, n, cfg.minibatch_size):
                end = start + cfg.minibatch_size
                stats = self._step({k: shuffled[k][start:end] if k in shuffled else None for k in batch})
                for key, value in stats.items():
                    sums[key] = sums.get(key, 0.0) + value
                steps += 1
        return {f"losses/{k}": float(v) / steps for k, v in sums.items()}

    def _step(self, mb: dict[str, torch.Tensor | None]) -> dict[str, torch.Tensor]:
        cfg = self.cfg
        adv = mb["advantage"]
        if adv.numel() > 1:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        logits, alpha, beta_ = self.actor(mb["obs"], mb["mask"])
        logp_all = logits.log_softmax(-1)
        logp_k = logp_all.gather(1, mb["k"][:, None]).squeeze(1)
        entropy = -(logp_all.exp() * logp_all).sum(-1).mean()
        log_ratio = logp_k - mb["logp_k"]
        ratio = log_ratio.exp()
        pg_loss = -torch.min(ratio * adv, ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * adv).mean()
        value = self.critic(mb["obs"])
        v_loss = (value - mb["returns"]).square().mean()
        loss = pg_loss + cfg.vf_coef * v_loss - cfg.ent_coef * entropy
        stats = {
            "policy_loss": pg_loss.detach(),
            "value_loss": v_loss.detach(),
            "entropy": entropy.detach(),
            "approx_kl": ((ratio - 1) - log_ratio).mean().detach(),
            "clipfrac": ((ratio - 1).abs() > cfg.clip).float().mean().detach(),
        }
        if alpha is not None:
            p = self.layout.time_param(mb["k"])[:, None]
            dist = beta(alpha.gather(1, p).squeeze(1), beta_.gather(1, p).squeeze(1))
            log_ratio_u = dist.log_prob(mb["u"]) - mb["logp_u"]
            ratio_u = log_ratio_u.exp()
            pg_u = -torch.min(ratio_u * adv, ratio_u.clamp(1 - cfg.clip, 1 + cfg.clip) * adv).mean()
            entropy_u = dist.entropy().mean()
            loss = loss + pg_u - cfg.ent_coef * entropy_u
            stats.update(
                time_policy_loss=pg_u.detach(),
                time_entropy=entropy_u.detach(),
                time_approx_kl=((ratio_u - 1) - log_ratio_u).mean().detach(),
            )
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(
            [*self.actor.parameters(), *self.critic.parameters()], cfg.max_grad_norm
        )
        self.opt.step()
        return stats

    # ------------------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "obs_norm": self.normalizer.state_dict(),
            "optim": self.opt.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.normalizer.load_state_dict(state["obs_norm"])
        self.opt.load_state_dict(state["optim"])
