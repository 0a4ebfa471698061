"""HyAR's configuration. Frozen; validated on construction; documented in docs/baselines.md."""

from __future__ import annotations

import dataclasses
from typing import Any

from baselines.common import validate
from baselines.common.budget import config_for_budget
from drone_charger_marl.errors import ConfigError

_POSITIVE_INTS = (
    "embed_dim",
    "latent_dim",
    "policy_delay",
    "batch_size",
    "buffer_size",
    "warmup_steps",
    "vae_batch_size",
    "repr_every",
    "total_steps",
    "eval_every",
    "eval_deployments",
    "checkpoint_every",
    "bounds_samples",
    "num_envs",
    "train_freq",
    "gradient_steps",
)
_NON_NEGATIVE_INTS = ("pretrain_steps", "repr_steps")


@dataclasses.dataclass(frozen=True)
class HyARConfig:
    """All of HyAR's settings (HyAR's values where its paper gives them, TD3's otherwise)."""

    embed_dim: int = 6
    """Size of a discrete action's embedding e (row of the table)."""
    latent_dim: int = 6
    """Size of the continuous latent z of the conditional VAE."""
    hidden: tuple[int, ...] = (256, 256)
    """Hidden widths of the actor and of each critic."""
    vae_hidden: tuple[int, ...] = (256, 256)
    """Hidden widths of the VAE's encoder and decoder."""
    actor_lr: float = 3e-4
    """Adam learning rate of the latent actor."""
    critic_lr: float = 3e-4
    """Adam learning rate of the twin critic."""
    gamma: float = 0.995
    """Discount factor (the paper's lambda)."""
    tau: float = 5e-3
    """Soft target update."""
    policy_delay: int = 2
    """Critic steps per actor step (TD3)."""
    batch_size: int = 128
    """TD3 mini-batch size."""
    buffer_size: int = 100_000
    """Replay capacity (shared by the policy and the representation)."""
    exploration_noise: float = 0.1
    """Std of the Gaussian noise on the actor's latent output while acting."""
    target_noise: float = 0.2
    """TD3 target smoothing noise std."""
    target_noise_clip: float = 0.5
    """TD3 target smoothing noise clip."""
    warmup_steps: int = 5_000
    """Uniform random actions (over the masked joint actions, u uniform) before the representation is trained."""
    pretrain_steps: int = 5_000
    """VAE steps on the warm-up data before policy learning."""
    vae_lr: float = 1e-4
    """Adam learning rate of table, encoder and decoder."""
    vae_batch_size: int = 64
    """VAE mini-batch size."""
    repr_every: int = 1_000
    """During policy learning, train the representation every this many updates..."""
    repr_steps: int = 50
    """...for this many VAE steps, then recompute the latent ranges."""
    kl_weight: float = 0.5
    """Weight of the KL term of the VAE loss."""
    dyn_weight: float = 1.0
    """Weight of the dynamics-prediction term (predicting s' - s) of the VAE loss."""
    latent_percentile: float = 2.0
    """Latent-range constraint: the actor's [-1, 1] output maps onto the [p, 100 - p] percentile box of e and z."""
    bounds_samples: int = 5_000
    """Replay transitions used to compute that box."""
    total_steps: int = 200_000
    """Environment steps of training (warm-up included)."""
    eval_every: int = 5_000
    """Evaluate on the held-out train deployments every this many steps."""
    eval_deployments: int = 20
    """The last this many train deployments are held out for evaluation."""
    checkpoint_every: int = 5_000
    """Checkpoint after every this many steps (between episodes with one env)."""
    reward: str = "paper"
    """Training reward of the env (``paper`` | ``sparse``)."""
    num_envs: int = 1
    """Envs collected from at once: 1 is one ``JointEnv``; N > 1 a ``JointVectorEnv`` of N envs."""
    train_freq: int = 1
    """A round of updates after every this many steps of the (vector) env, i.e. every
    ``train_freq * num_envs`` env steps (SB3's ``train_freq``)."""
    gradient_steps: int = 1
    """Updates per round (SB3's ``gradient_steps``); the defaults are one update per env step."""

    def __post_init__(self) -> None:
        validate.fields(self, _POSITIVE_INTS, validate.int_at_least, 1)
        validate.fields(self, _NON_NEGATIVE_INTS, validate.int_at_least, 0)
        validate.fields(self, ("hidden", "vae_hidden"), validate.widths)
        validate.fields(self, ("actor_lr", "critic_lr", "vae_lr", "gamma", "tau"), validate.unit_interval)
        names = ("exploration_noise", "target_noise", "target_noise_clip", "kl_weight", "dyn_weight")
        validate.fields(self, names, validate.non_negative)
        validate.percentile("latent_percentile", self.latent_percentile)
        if self.warmup_steps < self.batch_size:
            raise ConfigError(
                f"warmup_steps ({self.warmup_steps}) must be >= batch_size ({self.batch_size})."
            )
        if self.reward not in ("paper", "sparse"):
            raise ConfigError(f"reward ({self.reward!r}) must be 'paper' or 'sparse'.")

    @property
    def action_dim(self) -> int:
        """Size of the actor's output: [e, z]."""
        return self.embed_dim + self.latent_dim

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HyARConfig:
        values = validate.without_retired(data, RETIRED_FIELDS, "HyAR")
        known = {f.name for f in dataclasses.fields(cls)}
        if set(values) - known:
            raise ConfigError(
                f"unknown HyAR config fields {sorted(set(values) - known)}; known: {sorted(known)}."
            )
        for name in ("hidden", "vae_hidden"):
            if name in values:
                values[name] = tuple(values[name])
        return cls(**values)


RETIRED_FIELDS: dict[str, Any] = {"relabel": True, "use_masks": True}
"""Fields deleted because no registered competitor used their other values (``validate.without_retired``):
``relabel=False`` (HyAR without representation-shift relabelling, the paper's HyAR-RSC ablation) and
``use_masks=False`` (nearest embedding over every action, the env's joint mask ignored)."""

BUDGET_LENGTHS: dict[str, dict[str, int]] = {
    "smoke": {
        "warmup_steps": 200,
        "pretrain_steps": 20,
        "repr_every": 100,
        "repr_steps": 5,
        "batch_size": 32,
        "vae_batch_size": 32,
        "buffer_size": 5_000,
        "bounds_samples": 500,
        "eval_every": 300,
        "checkpoint_every": 200,
        "eval_deployments": 3,
    },
    "cpu": {},
    # 16 envs, 2 updates per 16 env steps: 1/8 of the paper-style one update per env step
    "1M": {"num_envs": 16, "gradient_steps": 2, "eval_every": 20_000, "checkpoint_every": 20_000},
    "paper": {"eval_every": 50_000, "checkpoint_every": 50_000},
}
"""HyAR lengths per leaderboard budget (the env-step count comes from the budget)."""


def budget_config(budget: str, env_steps: int, **overrides: Any) -> HyARConfig:
    """The config for a named budget of ``env_steps`` steps, ``overrides`` on top."""
    if budget not in BUDGET_LENGTHS:
        raise ConfigError(f"budget ({budget!r}) has no HyAR lengths; known: {sorted(BUDGET_LENGTHS)}.")
    return config_for_budget(
        HyARConfig, {"total_steps": ("env_steps", env_steps)}, BUDGET_LENGTHS[budget], overrides
    )
