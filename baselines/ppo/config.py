"""The PPO core's configuration: frozen, validated on construction, documented in docs/baselines.md.

``PPOConfig``'s defaults are the ``paper`` budget's settings (256 envs x 64 steps a rollout, 4
epochs of 4,096-sample minibatches); ``BUDGET_PRESETS`` holds what each leaderboard budget
changes, and ``budget_config`` builds a run's config from a budget (``config_for_budget``).
``COMPETITORS`` is what makes HPPO and PPO-Mask two configurations of one core.

Env options (any learner may use them; recorded in the submission, ``drone_charger_marl.options``):
``reward`` (``sparse``, ``paper`` or ``rate``, with rho updated Dinkelbach's way from the rollouts'
finished episodes), ``observation`` (``spec`` or ``relative``) and ``train_distribution`` (``split``
or ``generator``). The defaults are HPPO's and PPO-Mask's as they were before these options.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from baselines.common import validate
from baselines.common.budget import config_for_budget
from baselines.common.splits import GENERATOR_DEPLOYMENTS
from drone_charger_marl import constants as C
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.observation import OBSERVATIONS
from drone_charger_marl.options import check_option
from drone_charger_marl.reward import REWARD_KINDS, check_rate

ACTIONS = ("hybrid", "discrete")
REWARDS = REWARD_KINDS
RATE_REWARD_SCALE = 1.0
"""``reward_scale`` that ``competitor_config`` / ``budget_config`` give ``reward="rate"`` unless it is
set: the rate reward is in utility units already (a return is u(E) - rho t(E), at most 1)."""

_POSITIVE_INTS = (
    "num_envs",
    "n_steps",
    "n_epochs",
    "minibatch_size",
    "total_steps",
    "eval_every",
    "eval_deployments",
    "checkpoint_every",
    "generator_deployments",
)


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """Every setting of a PPO run (CleanRL's / SB3's PPO defaults where the brief's probe gave none)."""

    actions: str = "hybrid"
    """``hybrid`` (HPPO): a masked categorical over the 2m joint actions plus a Beta head for the time
    (Fan et al.'s parameterised-action PPO). ``discrete`` (PPO-Mask): one masked categorical over
    Discrete(2m x len(times)), joint action x time (the paper's DQN adapter, SPEC 7)."""
    times: tuple[float, ...] = C.DQN_TIMES
    """Discrete only: the times of the discrete adapter (the paper's DQN: {4, 6, 8})."""
    hidden: tuple[int, ...] = (128, 128)
    """Hidden widths of the actor trunk (shared by its heads) and of the critic; tanh activations."""
    num_envs: int = 256
    """Environments of the ``JointVectorEnv`` stepped together (one batched forward pass a step)."""
    n_steps: int = 64
    """Steps per env per rollout: a rollout is ``num_envs x n_steps`` env steps (the last one cut
    to end the run at exactly ``total_steps``)."""
    n_epochs: int = 4
    """Passes over each rollout."""
    minibatch_size: int = 4096
    """Samples per gradient step."""
    lr: float = 3e-4
    """Adam learning rate (one optimiser over actor and critic, eps 1e-5)."""
    gamma: float = 0.999
    """Discount factor (per stage; episodes are 11-123 stages long)."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip: float = 0.2
    """PPO ratio clip; hybrid: applied to the discrete and to the time ratio separately (Fan et al.)."""
    ent_coef: float = 0.01
    """Entropy bonus weight (hybrid: the categorical's entropy plus the chosen Beta's)."""
    vf_coef: float = 0.5
    """Weight of the critic's squared error."""
    max_grad_norm: float = 0.5
    """Gradients are clipped to this global norm."""
    reward: str = "sparse"
    """The env's training reward option (``sparse``: the objective at the episode's end, 0 on failure;
    ``paper``: SPEC 5's four cases; ``rate``: utility gained minus rho x time taken per stage, a
    failed episode -1 in all, rho updated after each rollout, see ``rate_step``). Any learner may
    use any; scoring is the objective always."""
    reward_scale: float = 1000.0
    """Learner-side reward normalisation: rewards are multiplied by this before GAE (the sparse
    objective is about 1e-3; x1000 puts returns near 1). Not an env option. The builders give
    ``reward="rate"`` ``RATE_REWARD_SCALE`` (1) unless this is set."""
    rate_init: float = 0.0
    """``reward="rate"``: rho of the first rollout (utility per time unit); 0 is Dinkelbach's start
    (the first policies maximise utility, then time counts as the objective grows)."""
    rate_step: float = 1.0
    """``reward="rate"``: after each rollout in which episodes ended, rho <- (1 - rate_step) rho +
    rate_step x (mean objective u/t of those episodes, 0 for a failure), in (0, 1]; 1 is Dinkelbach's
    update (rho = the objective of the current policy)."""
    observation: str = "spec"
    """The env's observation option: ``spec`` (SPEC's vector) or ``relative`` (with flight times and
    energy left to the next target and to each charging point, drone_charger_marl.observation)."""
    train_distribution: str = "split"
    """Training deployments: ``split`` (the scenario's standard train split minus the held-out ones)
    or ``generator`` (``generator_deployments`` fresh ones from the scenario's generator, seeds disjoint
    from the standard set's; baselines.common.splits). The held-out evaluation ones are the same."""
    generator_deployments: int = GENERATOR_DEPLOYMENTS
    """``train_distribution="generator"``: how many generator deployments the run trains on."""
    total_steps: int = 8_000_000
    """Env steps of training (from the budget)."""
    eval_every: int = 100_000
    """Evaluate the deterministic policy on the held-out train deployments after the rollout that
    crosses each multiple of this many steps (and at the end)."""
    eval_deployments: int = 20
    """The last this many train deployments are held out for evaluation and the choice of policy.pt."""
    checkpoint_every: int = 500_000
    """Write checkpoint.pt after the rollout that crosses each multiple of this many steps (and at the end)."""

    def __post_init__(self) -> None:
        validate.fields(self, _POSITIVE_INTS, validate.positive_int)
        validate.one_of("actions", self.actions, ACTIONS)
        check_option("reward", self.reward, REWARDS)
        check_option("observation", self.observation, OBSERVATIONS)
        check_option("train_distribution", self.train_distribution, C.TRAIN_DISTRIBUTIONS)
        check_rate(self.rate_init, "rate_init")
        validate.unit_interval("rate_step", self.rate_step)
        validate.widths("hidden", self.hidden)
        if (
            not isinstance(self.times, tuple)
            or not self.times
            or not all(isinstance(t, (int, float)) and not isinstance(t, bool) and t >= 0 for t in self.times)
        ):
            raise ConfigError(f"times ({self.times!r}) must be a non-empty tuple of numbers >= 0.")
        validate.fields(self, ("lr", "gamma", "clip"), validate.unit_interval)
        validate.unit_interval("gae_lambda", self.gae_lambda, closed_low=True)
        validate.fields(self, ("ent_coef", "vf_coef", "max_grad_norm"), validate.non_negative, True)
        if (
            isinstance(self.reward_scale, bool)
            or not isinstance(self.reward_scale, (int, float))
            or not self.reward_scale > 0
        ):
            raise ConfigError(f"reward_scale ({self.reward_scale!r}) must be a number > 0.")

    @property
    def rollout_steps(self) -> int:
        """Env steps of a whole rollout."""
        return self.num_envs * self.n_steps

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PPOConfig:
        values = validate.without_retired(data, RETIRED_FIELDS, "PPO")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigError(f"unknown PPO config fields {unknown}; known: {sorted(known)}.")
        for name in ("hidden", "times"):
            if isinstance(values.get(name), list):
                values[name] = tuple(values[name])
        return cls(**values)


RETIRED_FIELDS: dict[str, Any] = {
    "time_params": "type",
    "use_masks": True,
    "norm_obs": True,
    "norm_adv": True,
}
"""Fields deleted because no registered competitor used their other values, with the value every
saved config holds (``validate.without_retired``): ``time_params="action"`` (one Beta per joint
action), ``use_masks=False`` (no action mask) and ``norm_obs`` / ``norm_adv=False`` (raw observations,
raw advantages) were never registered: observations are always normalised by a running mean and
variance (saved with the policy, clipped to [-10, 10]) and advantages per minibatch."""

COMPETITORS: dict[str, dict[str, Any]] = {
    "HPPO": {"actions": "hybrid"},
    "PPO-Mask": {"actions": "discrete"},
}
"""What each competitor sets; the rest of ``PPOConfig`` is shared."""

BUDGET_PRESETS: dict[str, dict[str, Any]] = {
    "smoke": {
        "num_envs": 16,
        "n_steps": 16,
        "n_epochs": 2,
        "minibatch_size": 128,
        "eval_every": 500,
        "checkpoint_every": 500,
        "eval_deployments": 3,
    },
    "cpu": {
        "num_envs": 32,
        "n_steps": 16,
        "n_epochs": 10,
        "minibatch_size": 256,
        "eval_every": 5_000,
        "checkpoint_every": 10_000,
    },
    "1M": {},
    "paper": {},
}
"""Per leaderboard budget (the env-step count comes from the budget). ``paper`` (8e6): the class
defaults, 16,384 env steps and 16 gradient steps a rollout (488 rollouts). ``cpu`` (40,000): 512-step
rollouts (32 envs x 16) with 10 epochs of 256-sample minibatches: 79 rollouts and about 1,560
gradient steps, where paper-sized rollouts would give 3 rollouts and ~40 gradient steps."""


def _reward_defaults(values: dict[str, Any]) -> dict[str, Any]:
    """``values`` with ``reward_scale = RATE_REWARD_SCALE`` when they ask for ``reward="rate"`` and
    set no scale (the default scale, 1000, is the sparse objective's)."""
    if values.get("reward") == "rate" and "reward_scale" not in values:
        return {**values, "reward_scale": RATE_REWARD_SCALE}
    return values


def competitor_config(name: str, **values: Any) -> PPOConfig:
    """``PPOConfig`` of competitor ``name`` (HPPO / PPO-Mask) with ``values`` set."""
    if name not in COMPETITORS:
        raise ConfigError(f"PPO competitor ({name!r}) is not one of {list(COMPETITORS)}.")
    return PPOConfig(**{**COMPETITORS[name], **_reward_defaults(values)})


def budget_config(budget: str, env_steps: int, name: str = "HPPO", **overrides: Any) -> PPOConfig:
    """The config of competitor ``name`` for a named budget of ``env_steps`` steps, ``overrides`` on top."""
    if budget not in BUDGET_PRESETS:
        raise ConfigError(f"budget ({budget!r}) has no PPO presets; known: {sorted(BUDGET_PRESETS)}.")
    if name not in COMPETITORS:
        raise ConfigError(f"PPO competitor ({name!r}) is not one of {list(COMPETITORS)}.")
    fixed = sorted(set(overrides) & set(COMPETITORS[name]))
    if fixed:
        raise ConfigError(
            f"overrides {fixed}: {name} is defined by {COMPETITORS[name]}; train the other competitor instead."
        )
    return config_for_budget(
        PPOConfig,
        {"total_steps": ("env_steps", env_steps)},
        {**COMPETITORS[name], **BUDGET_PRESETS[budget]},
        _reward_defaults(dict(overrides)),
    )
