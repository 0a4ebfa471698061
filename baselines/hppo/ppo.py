"""HPPO's rollout storage, GAE and update (Fan et al., 2019).

Per step the agent samples k from the masked categorical head and u from the Gaussian of
parameter k; both log-probabilities are stored. The update optimises two clipped surrogates,
one per head, with their own ratios and the same GAE advantage, plus the shared critic's
squared error and an entropy bonus; only the chosen parameter's Gaussian enters the loss.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from baselines.hppo.config import HPPOConfig
from baselines.hppo.networks import Critic, HybridActor


@dataclasses.dataclass
class Rollout:
    """Whole episodes of experience, in order; ``last_value`` bootstraps truncated ends."""

    obs: list[np.ndarray] = dataclasses.field(default_factory=list)
    mask: list[np.ndarray] = dataclasses.field(default_factory=list)
    k: list[int] = dataclasses.field(default_factory=list)
    u: list[float] = dataclasses.field(default_factory=list)
    logp_d: list[float] = dataclasses.field(default_factory=list)
    logp_c: list[float] = dataclasses.field(default_factory=list)
    value: list[float] = dataclasses.field(default_factory=list)
    reward: list[float] = dataclasses.field(default_factory=list)
    terminal: list[bool] = dataclasses.field(default_factory=list)
    """True for a real termination (no bootstrap)."""
    episode_end: list[bool] = dataclasses.field(default_factory=list)
    """True at the last step of an episode (terminated or truncated)."""
    bootstrap: list[float] = dataclasses.field(default_factory=list)
    """V(s') at a truncated episode end, 0 elsewhere."""

    def __len__(self) -> int:
        return len(self.k)

    def advantages(self, gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
        """GAE advantages and returns (truncation bootstraps from V(s'), termination does not)."""
        n = len(self)
        adv = np.zeros(n, dtype=np.float64)
        values = np.asarray(self.value, dtype=np.float64)
        running = 0.0
        for t in range(n - 1, -1, -1):
            if self.episode_end[t]:
                next_value = 0.0 if self.terminal[t] else self.bootstrap[t]
                running = 0.0
            else:
                next_value = values[t + 1]
            delta = self.reward[t] + gamma * next_value - values[t]
            running = delta + gamma * lam * running
            adv[t] = running
        return adv, adv + values


class HPPOAgent:
    """Actor, critic, one Adam optimiser over both, and the sampling/update rules."""

    def __init__(self, obs_dim: int, num_actions: int, cfg: HPPOConfig, generator: torch.Generator) -> None:
        self.cfg = cfg
        self.generator = generator
        self.actor = HybridActor(obs_dim, num_actions, cfg.hidden, cfg.init_log_std, generator)
        self.critic = Critic(obs_dim, cfg.hidden, generator)
        self.opt = torch.optim.Adam(
            [*self.actor.parameters(), *self.critic.parameters()], lr=cfg.lr, eps=1e-5
        )

    def _mask(self, mask: np.ndarray) -> torch.Tensor | None:
        return torch.as_tensor(np.asarray(mask, dtype=bool)).unsqueeze(0) if self.cfg.use_masks else None

    @torch.no_grad()
    def sample(self, obs: np.ndarray, mask: np.ndarray) -> tuple[int, float, float, float, float]:
        """(k, u, log pi_d(k), log pi_c(u | k), V(s)) with u unclipped (the env map clips it)."""
        o = torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0)
        dist_d, dist_c = self.actor.distributions(o, self._mask(mask))
        k = int(torch.multinomial(dist_d.probs, 1, generator=self.generator)[0, 0])
        mean, std = dist_c.loc[0, k], dist_c.scale[0, k]
        u = mean + std * torch.randn((), generator=self.generator)
        logp_c = gaussian_log_prob(u, mean, std)
        return (
            k,
            float(u),
            float(dist_d.logits[0, k] - dist_d.logits[0].logsumexp(-1)),
            float(logp_c),
            float(self.critic(o)[0]),
        )

    @torch.no_grad()
    def sample_batch(
        self, obs: np.ndarray, mask: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``sample`` for a batch (B, obs) / (B, K): arrays (k, u, log pi_d(k), log pi_c(u | k), V(s))."""
        o = torch.as_tensor(obs, dtype=torch.float32)
        m = torch.as_tensor(np.asarray(mask, dtype=bool)) if self.cfg.use_masks else None
        dist_d, dist_c = self.actor.distributions(o, m)
        k = torch.multinomial(dist_d.probs, 1, generator=self.generator)[:, 0]
        mean = dist_c.loc.gather(1, k[:, None])[:, 0]
        std = dist_c.scale.gather(1, k[:, None])[:, 0]
        u = mean + std * torch.randn(k.shape, generator=self.generator)
        logits = dist_d.logits
        logp_d = logits.gather(1, k[:, None])[:, 0] - logits.logsumexp(-1)
        return (
            k.numpy(),
            u.numpy(),
            logp_d.numpy(),
            gaussian_log_prob(u, mean, std).numpy(),
            self.critic(o).numpy(),
        )

    @torch.no_grad()
    def greedy(self, obs: np.ndarray, mask: np.ndarray) -> tuple[int, float]:
        """The mode: argmax of the (masked) logits and the mean of that action's parameter."""
        o = torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0)
        logits, means = self.actor(o, self._mask(mask))
        k = int(logits[0].argmax())
        return k, float(means[0, k])

    @torch.no_grad()
    def value(self, obs: np.ndarray) -> float:
        return float(self.critic(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))[0])

    @torch.no_grad()
    def value_batch(self, obs: np.ndarray) -> np.ndarray:
        """V(s) of a (B, obs) batch."""
        return self.critic(torch.as_tensor(obs, dtype=torch.float32)).numpy()

    def update(self, ro: Rollout, rng: np.random.Generator) -> dict[str, float]:
        """``n_epochs`` passes of mini-batch PPO over the rollout; mean losses under ``losses/``."""
        cfg = self.cfg
        adv_np, ret_np = ro.advantages(cfg.gamma, cfg.gae_lambda)
        obs = torch.as_tensor(np.asarray(ro.obs), dtype=torch.float32)
        mask = torch.as_tensor(np.asarray(ro.mask, dtype=bool)) if cfg.use_masks else None
        k = torch.as_tensor(ro.k, dtype=torch.long)
        u = torch.as_tensor(ro.u, dtype=torch.float32)
        old_d = torch.as_tensor(ro.logp_d, dtype=torch.float32)
        old_c = torch.as_tensor(ro.logp_c, dtype=torch.float32)
        adv = torch.as_tensor(adv_np, dtype=torch.float32)
        ret = torch.as_tensor(ret_np, dtype=torch.float32)
        sums: dict[str, float] = {}
        n_batches = 0
        for _ in range(cfg.n_epochs):
            order = rng.permutation(len(ro))
            for start in range(0, len(ro), cfg.minibatch_size):
                idx = torch.as_tensor(order[start : start + cfg.minibatch_size])
                dist_d, dist_c = self.actor.distributions(obs[idx], None if mask is None else mask[idx])
                kb = k[idx]
                logp_d = dist_d.log_prob(kb)
                mean = dist_c.loc.gather(1, kb[:, None])[:, 0]
                std = dist_c.scale.gather(1, kb[:, None])[:, 0]
                logp_c = gaussian_log_prob(u[idx], mean, std)
                a = adv[idx]
                a = (a - a.mean()) / (a.std() + 1e-8) if len(idx) > 1 else a
                losses = {}
                for head, logp, old in (("discrete", logp_d, old_d[idx]), ("continuous", logp_c, old_c[idx])):
                    ratio = (logp - old).exp()
                    surrogate = torch.min(ratio * a, ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * a)
                    losses[f"losses/policy_{head}"] = -surrogate.mean()
                    losses[f"losses/clip_fraction_{head}"] = ((ratio - 1).abs() > cfg.clip).float().mean()
                value_loss = F.mse_loss(self.critic(obs[idx]), ret[idx])
                entropy = dist_d.entropy().mean() + (0.5 + 0.5 * np.log(2 * np.pi) + std.log()).mean()
                loss = (
                    losses["losses/policy_discrete"]
                    + losses["losses/policy_continuous"]
                    + cfg.vf_coef * value_loss
                    - cfg.ent_coef * entropy
                )
                self.opt.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(
                    [*self.actor.parameters(), *self.critic.parameters()], cfg.max_grad_norm
                )
                self.opt.step()
                losses.update({"losses/value": value_loss, "losses/entropy": entropy, "losses/total": loss})
                for key, v in losses.items():
                    sums[key] = sums.get(key, 0.0) + float(v.detach())
                n_batches += 1
        out = {key: v / max(n_batches, 1) for key, v in sums.items()}
        out["losses/std_mean"] = float(self.actor.log_std.detach().exp().mean())
        return out

    def state_dict(self) -> dict[str, Any]:
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "opt": self.opt.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.opt.load_state_dict(state["opt"])


def gaussian_log_prob(x: torch.Tensor, mean: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    """log N(x; mean, std^2), elementwise."""
    return -0.5 * ((x - mean) / std) ** 2 - std.log() - 0.5 * np.log(2 * np.pi)
