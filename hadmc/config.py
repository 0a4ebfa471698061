"""HaDMC's configuration: every hyperparameter of the paper's Table "Setup for model training".

Defaults are the paper's values; where the paper gives none (network widths, the decoder's
learning rate, the target-noise clip, the latent bounds) the choice is documented in
docs/hadmc.md. ``budget_config`` scales lengths (and the step sizes a shorter budget needs) to a
named leaderboard budget; ``BUDGET_LENGTHS`` is the one table of what each budget changes.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from baselines.common import validate
from baselines.common.budget import config_for_budget
from drone_charger_marl.errors import ConfigError

VERSION = "2.0"
"""The leaderboard version of HaDMC and its ablations (2.0: the paper's method at every budget)."""

VARIANTS = ("full", "no_aae", "no_ml")
"""``full``: HaDMC; ``no_aae``: HaDMC-AAE (no AAE); ``no_ml``: HaDMC-ML (no mutual learning)."""

VARIANT_NAMES = {"full": "HaDMC", "no_aae": "HaDMC-AAE", "no_ml": "HaDMC-ML"}
"""Leaderboard name of each variant."""

_POSITIVE_INTS = (
    "kappa1",
    "kappa2",
    "policy_delay",
    "batch_size",
    "buffer_size",
    "pretrain_buffer_size",
    "pretrain_batch_size",
    "total_steps",
    "eval_every",
    "eval_deployments",
    "checkpoint_every",
    "num_envs",
    "train_freq",
    "gradient_steps",
)


@dataclasses.dataclass(frozen=True)
class HaDMCConfig:
    """All of HaDMC's settings. Frozen; validated on construction."""

    variant: str = "full"
    """Which model: one of ``VARIANTS``."""
    kappa1: int = 6
    """Size of the latent discrete action z and of each embedding-table row."""
    kappa2: int = 14
    """Size of the latent continuous action x and of the AAE's code h (HaDMC-AAE uses 1: x is the time)."""
    hidden: tuple[int, ...] = (256, 256)
    """Hidden widths of the actor trunk and of each critic (not given by the paper)."""
    decoder_hidden: tuple[int, ...] = (128, 128)
    """Hidden widths of the AAE's encoder, decoder and discriminator (not given by the paper)."""
    lr: float = 4e-5
    """Learning rate eta of actor and critics."""
    gamma: float = 0.995
    """Discount ratio lambda."""
    tau: float = 5e-3
    """Soft-update coefficient delta of the target networks (TD3's; the paper keeps TD3's settings)."""
    policy_delay: int = 30
    """Critic steps per actor step and target update."""
    batch_size: int = 256
    """Policy mini-batch b_mu (also the number of tuples collected before updates start)."""
    buffer_size: int = 10_000
    """Capacity of the policy replay buffer R_mu."""
    exploration_noise: float = 0.1
    """Std sigma of the Gaussian noise on every element of z and x while acting."""
    target_noise: float = 0.4
    """Std sigma' of the target policy's smoothing noise."""
    target_noise_clip: float = 0.5
    """That noise is clipped to [-clip, clip] (the paper says "clipped", not to what: TD3's 0.5)."""
    pretrain_buffer_size: int = 100_000
    """Capacity of R_pi, filled by a uniform random policy over valid (a_dis, a_con). Its env steps
    count against ``total_steps`` (HaDMC-AAE, which pre-trains nothing, collects none)."""
    pretrain_steps: int = 200_000
    """Decoder pre-training steps n_pi."""
    pretrain_batch_size: int = 1024
    """Decoder mini-batch b_pi."""
    decoder_lr: float = 1e-3
    """Adam learning rate of table, encoder, decoder and discriminator (not given by the paper)."""
    alpha1: float = 0.5
    """Weight of the embedding term in the reconstruction loss L1."""
    alpha2: float = 0.5
    """Weight of the encoder-code term in the discriminator loss L2."""
    latent_percentile: float = 2.0
    """x in [-1, 1] is mapped onto [p, 100 - p] percentiles of the encoder's codes, per dimension."""
    total_steps: int = 8_000_000
    """Every environment step of the run: R_pi's collection plus n_mu of policy training."""
    eval_every: int = 20_000
    """Evaluate on the held-out train deployments every this many steps."""
    eval_deployments: int = 20
    """The last this many train deployments are held out for evaluation (one greedy episode each)."""
    checkpoint_every: int = 20_000
    """Checkpoint after every this many steps (between episodes with one env)."""
    num_envs: int = 1
    """Envs the policy collects from at once: 1 is one ``JointEnv`` (the paper's); N > 1 a
    ``JointVectorEnv`` of N envs (``baselines.common.loop``). R_pi's collection uses one env."""
    train_freq: int = 1
    """A round of updates after every this many steps of the (vector) env, i.e. every
    ``train_freq * num_envs`` env steps (SB3's ``train_freq``)."""
    gradient_steps: int = 1
    """TD3 updates per round (SB3's ``gradient_steps``): ``gradient_steps / (train_freq * num_envs)``
    updates per env step; the defaults are the paper's one update per env step."""

    def __post_init__(self) -> None:
        validate.one_of("variant", self.variant, VARIANTS)
        validate.fields(self, _POSITIVE_INTS, validate.positive_int)
        validate.int_at_least("pretrain_steps", self.pretrain_steps, 0)
        validate.fields(self, ("hidden", "decoder_hidden"), validate.widths)
        validate.fields(self, ("lr", "decoder_lr", "tau", "gamma"), validate.unit_interval)
        validate.fields(self, ("alpha1", "alpha2"), validate.open_unit_interval, "the paper's range")
        validate.fields(
            self, ("exploration_noise", "target_noise", "target_noise_clip"), validate.non_negative
        )
        validate.percentile("latent_percentile", self.latent_percentile)
        if self.collected_before_policy >= self.total_steps:
            raise ConfigError(
                f"total_steps ({self.total_steps}) must exceed pretrain_buffer_size "
                f"({self.pretrain_buffer_size}): R_pi's collection counts against the budget."
            )

    @property
    def uses_aae(self) -> bool:
        """HaDMC-AAE has no AAE: x is read as the time directly."""
        return self.variant != "no_aae"

    @property
    def mutual_learning(self) -> bool:
        """Only full HaDMC lets L1 train the table and conditions the discriminator on (a_emb, s)."""
        return self.variant == "full"

    @property
    def x_dim(self) -> int:
        """Size of the actor's x head."""
        return self.kappa2 if self.uses_aae else 1

    @property
    def collected_before_policy(self) -> int:
        """Env steps of R_pi's random collection (0 for HaDMC-AAE, which pre-trains nothing)."""
        return self.pretrain_buffer_size if self.uses_aae else 0

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HaDMCConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ConfigError(f"unknown HaDMC config fields {sorted(unknown)}; known: {sorted(known)}.")
        values = dict(data)
        for name in ("hidden", "decoder_hidden"):
            if name in values:
                values[name] = tuple(values[name])
        return cls(**values)


BUDGET_LENGTHS: dict[str, dict[str, Any]] = {
    # smoke checks the pipeline end to end in seconds (its results are no measurement), so it also
    # shrinks the networks, which the paper does not give
    "smoke": {
        "hidden": (64, 64),
        "decoder_hidden": (32, 32),
        "pretrain_buffer_size": 500,
        "pretrain_steps": 20,
        "pretrain_batch_size": 256,
        "eval_every": 500,
        "checkpoint_every": 200,
        "eval_deployments": 3,
    },
    # cpu: 40k env steps in all, 1/200 of the paper's. The lengths shrink; the paper's lr 4e-5 with
    # one actor step every 30 critic steps would give the actor ~1,000 small steps in 30k, so the
    # step size and the actor's period shrink with the run (docs/hadmc.md, "Budgets").
    "cpu": {
        "pretrain_buffer_size": 10_000,
        "pretrain_steps": 2_000,
        "eval_every": 5_000,
        "checkpoint_every": 5_000,
        "lr": 3e-4,
        "policy_delay": 2,
    },
    # 1M: 1,000,000 env steps, 1/8 of the paper's, in about an hour on one core: the policy collects
    # from 16 envs and takes 2 updates per 16 env steps (1/8 of the paper's update-to-data ratio),
    # and the decoder 10,000 steps (1/20 of n_pi; ~100 passes over R_pi). The ~112,000 critic steps
    # get cpu's step sizes, for cpu's reason (docs/hadmc.md, "Budgets").
    "1M": {
        "pretrain_steps": 10_000,
        "num_envs": 16,
        "train_freq": 1,
        "gradient_steps": 2,
        "lr": 3e-4,
        "policy_delay": 2,
    },
    "paper": {},
}
"""What each leaderboard budget changes from the paper's settings (the env-step count comes from
the budget itself). The same for HaDMC and both ablations: they differ only in ``variant``."""


def budget_config(budget: str, env_steps: int, variant: str = "full", **overrides: Any) -> HaDMCConfig:
    """The config for a named budget of ``env_steps`` env steps in all, with ``overrides`` on top."""
    if budget not in BUDGET_LENGTHS:
        raise ConfigError(f"budget ({budget!r}) has no HaDMC lengths; known: {sorted(BUDGET_LENGTHS)}.")
    arguments = {"variant": ("variant", variant), "total_steps": ("env_steps", env_steps)}
    return config_for_budget(HaDMCConfig, arguments, BUDGET_LENGTHS[budget], overrides)
