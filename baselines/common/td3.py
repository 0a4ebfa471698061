"""The TD3 update (Fujimoto et al., 2018), shared by every TD3-based competitor.

The actor is any module mapping observations to actions in [-1, 1]^d (HaDMC's emits the two
latent vectors z and x concatenated). Per ``update``: one critic step on the clipped
double-Q target with clipped Gaussian target-policy smoothing; every ``policy_delay``
critic steps, one actor step and a soft update of all three target networks. Adam runs fused
(one kernel for all parameters; several times faster than the per-tensor loop on CPU).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
from collections.abc import Iterator
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from baselines.common import validate
from baselines.common.networks import TwinCritic


@dataclasses.dataclass(frozen=True)
class TD3Hyperparameters:
    """What the TD3 update needs; the algorithm's own config builds one."""

    actor_lr: float
    """Adam learning rate of the actor."""
    critic_lr: float
    """Adam learning rate of the twin critic."""
    gamma: float
    """Discount factor."""
    tau: float
    """Soft-update coefficient of the target networks."""
    policy_delay: int
    """Critic steps per actor step (and per target update)."""
    target_noise: float
    """Std of the Gaussian noise added to the target actor's action."""
    target_noise_clip: float
    """That noise is clipped to [-clip, clip] before it is added."""

    def __post_init__(self) -> None:
        validate.fields(self, ("actor_lr", "critic_lr", "tau", "gamma"), validate.unit_interval)
        validate.int_at_least("policy_delay", self.policy_delay, 1)
        validate.fields(self, ("target_noise", "target_noise_clip"), validate.non_negative)


class TD3:
    """Actor, twin critic, their targets and optimisers, and the update rule."""

    def __init__(
        self,
        actor: nn.Module,
        critic: TwinCritic,
        hp: TD3Hyperparameters,
        generator: torch.Generator,
        device: torch.device,
    ) -> None:
        self.hp = hp
        self.device = device
        self.generator = generator
        self.actor = actor.to(device)
        self.critic = critic.to(device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=hp.actor_lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=hp.critic_lr, fused=True)
        self.critic_updates = 0
        self.last_actor_loss = float("nan")

    def _target_noise(self, like: torch.Tensor) -> torch.Tensor:
        noise = torch.randn(like.shape, generator=self.generator).to(self.device) * self.hp.target_noise
        return noise.clamp(-self.hp.target_noise_clip, self.hp.target_noise_clip)

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """One critic step (and an actor step every ``policy_delay``); losses under ``losses/``."""
        obs, action, next_obs = batch["obs"], batch["action"], batch["next_obs"]
        with torch.no_grad():
            next_action = self.actor_target(next_obs)
            next_action = (next_action + self._target_noise(next_action)).clamp(-1.0, 1.0)
            q1_t, q2_t = self.critic_target(next_obs, next_action)
            target = batch["reward"] + self.hp.gamma * (1.0 - batch["done"]) * torch.min(q1_t, q2_t)
        q1, q2 = self.critic(obs, action)
        critic_loss = F.mse_loss(q1, target) + F.mse_loss(q2, target)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        self.critic_updates += 1
        out = {"losses/critic": critic_loss.item(), "losses/q1_mean": q1.mean().item()}
        if self.critic_updates % self.hp.policy_delay == 0:
            with frozen(self.critic):  # the actor's loss moves the actor only: no critic gradients
                actor_loss = -self.critic.q1_value(obs, self.actor(obs)).mean()
                self.actor_opt.zero_grad(set_to_none=True)
                actor_loss.backward()
            self.actor_opt.step()
            self.last_actor_loss = actor_loss.item()
            soft_update(self.actor_target, self.actor, self.hp.tau)
            soft_update(self.critic_target, self.critic, self.hp.tau)
        out["losses/actor"] = self.last_actor_loss
        return out

    def state_dict(self) -> dict[str, Any]:
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "critic_updates": self.critic_updates,
            "last_actor_loss": self.last_actor_loss,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critic_target.load_state_dict(state["critic_target"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.critic_updates = int(state["critic_updates"])
        self.last_actor_loss = float(state["last_actor_loss"])


@contextlib.contextmanager
def frozen(module: nn.Module) -> Iterator[None]:
    """``module``'s trainable parameters without gradients inside the block (restored after)."""
    params = [p for p in module.parameters() if p.requires_grad]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


@torch.no_grad()
def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """target <- tau * source + (1 - tau) * target, parameter by parameter."""
    for t, s in zip(target.parameters(), source.parameters(), strict=True):
        t.lerp_(s, tau)
