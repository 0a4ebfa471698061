"""HPPO's configuration. Frozen; validated on construction; documented in docs/baselines.md."""

from __future__ import annotations

import dataclasses
from typing import Any

from baselines.common.budget import config_for_budget
from drone_charger_marl.errors import ConfigError

_POSITIVE_INTS = (
    "n_steps",
    "n_epochs",
    "minibatch_size",
    "total_steps",
    "eval_every",
    "eval_deployments",
    "checkpoint_every",
    "num_envs",
)


@dataclasses.dataclass(frozen=True)
class HPPOConfig:
    """All of HPPO's settings (PPO defaults of Schulman et al. / SB3 where Fan et al. give none)."""

    hidden: tuple[int, ...] = (256, 256)
    """Hidden widths of the actor trunk (shared by both heads) and of the critic."""
    lr: float = 3e-4
    """Adam learning rate of actor and critic."""
    gamma: float = 0.995
    """Discount factor (the paper's lambda)."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip: float = 0.2
    """PPO ratio clip, applied to the discrete and the continuous ratio separately (Fan et al.)."""
    n_steps: int = 2048
    """A rollout collects whole episodes until it holds at least this many steps."""
    n_epochs: int = 10
    """Passes over each rollout."""
    minibatch_size: int = 64
    """Mini-batch size of the PPO passes."""
    ent_coef: float = 0.01
    """Weight of the entropy bonus (discrete entropy + Gaussian entropy of the chosen parameter)."""
    vf_coef: float = 0.5
    """Weight of the critic's squared error."""
    max_grad_norm: float = 0.5
    """Gradients are clipped to this global norm."""
    init_log_std: float = -0.5
    """Initial log std of every Gaussian parameter (state-independent, learned)."""
    use_masks: bool = True
    """Mask the categorical head with the env's joint mask (masks advise; Fan et al. had none to use)."""
    total_steps: int = 200_000
    """Environment steps of training."""
    eval_every: int = 5_000
    """Evaluate the deterministic policy on the held-out train deployments after the rollout crossing each multiple."""
    eval_deployments: int = 20
    """The last this many train deployments are held out for evaluation."""
    checkpoint_every: int = 5_000
    """Checkpoint after the rollout crossing each multiple of this many steps (rollouts end at episode ends)."""
    reward: str = "paper"
    """Training reward of the env (``paper`` | ``sparse``)."""
    num_envs: int = 1
    """Environments stepped together while collecting. 1: one ``JointEnv`` (the original path). More:
    one native ``JointVectorEnv`` of that many envs, the policy sampled for all of them in one batched
    forward pass; each env contributes whole episodes, and an env whose episode ends once the rollout
    holds ``n_steps`` stops contributing (its next, unfinished episode is discarded and not counted).
    Resume is exact on both paths (docs/baselines.md); the two paths give different (equally valid)
    runs for the same seed."""

    def __post_init__(self) -> None:
        for name in _POSITIVE_INTS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} ({value!r}) must be a positive integer.")
        if (
            not isinstance(self.hidden, tuple)
            or not self.hidden
            or not all(isinstance(w, int) and not isinstance(w, bool) and w > 0 for w in self.hidden)
        ):
            raise ConfigError(f"hidden ({self.hidden!r}) must be a non-empty tuple of positive integers.")
        for name in ("lr", "gamma", "clip"):
            if not 0 < getattr(self, name) <= 1:
                raise ConfigError(f"{name} ({getattr(self, name)!r}) must be in (0, 1].")
        if not 0 <= self.gae_lambda <= 1:
            raise ConfigError(f"gae_lambda ({self.gae_lambda!r}) must be in [0, 1].")
        for name in ("ent_coef", "vf_coef", "max_grad_norm"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} ({getattr(self, name)!r}) must be >= 0.")
        if not -5 <= self.init_log_std <= 2:
            raise ConfigError(f"init_log_std ({self.init_log_std!r}) must be in [-5, 2].")
        if not isinstance(self.use_masks, bool):
            raise ConfigError(f"use_masks ({self.use_masks!r}) must be a bool.")
        if self.reward not in ("paper", "sparse"):
            raise ConfigError(f"reward ({self.reward!r}) must be 'paper' or 'sparse'.")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HPPOConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        if set(data) - known:
            raise ConfigError(
                f"unknown HPPO config fields {sorted(set(data) - known)}; known: {sorted(known)}."
            )
        values = dict(data)
        if "hidden" in values:
            values["hidden"] = tuple(values["hidden"])
        return cls(**values)


BUDGET_LENGTHS: dict[str, dict[str, int]] = {
    "smoke": {
        "n_steps": 128,
        "minibatch_size": 32,
        "n_epochs": 2,
        "eval_every": 300,
        "checkpoint_every": 200,
        "eval_deployments": 3,
    },
    "cpu": {},
    "paper": {"eval_every": 50_000, "checkpoint_every": 50_000},
}
"""HPPO lengths per leaderboard budget (the env-step count comes from the budget)."""


def budget_config(budget: str, env_steps: int, **overrides: Any) -> HPPOConfig:
    """The config for a named budget of ``env_steps`` steps, ``overrides`` on top."""
    if budget not in BUDGET_LENGTHS:
        raise ConfigError(f"budget ({budget!r}) has no HPPO lengths; known: {sorted(BUDGET_LENGTHS)}.")
    return config_for_budget(
        HPPOConfig, {"total_steps": ("env_steps", env_steps)}, BUDGET_LENGTHS[budget], overrides
    )
