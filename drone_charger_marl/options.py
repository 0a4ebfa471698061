"""The env options a learner may train with, and the record a trained policy carries of them.

Help a learner needs from the model is a public env option (issue 32, item 5), open to every
learner alike and recorded in the submission (SPEC v1.1, ``env`` and ``train_distribution``):

- ``reward``: ``"paper"`` (SPEC's default), ``"sparse"`` or ``"rate"`` (``reward.py``);
- ``observation``: ``"spec"`` (SPEC's default) or ``"relative"`` (``observation.py``);
- the training distribution, ``"split"`` (the scenario's standard train split, the default) or
  ``"generator"`` (fresh deployments of the scenario's generator, ``standard_set.generator_seed``).

A trained policy declares what it was trained with through an optional attribute
``training_record`` (a dict ``{"env": {option: value}, "train_distribution": "split" |
"generator"}``); ``training_record(policy)`` reads it with the defaults ``{}`` and ``"split"``
when it is absent. Episodes of the policy are then played on an env built with its
``observation`` option (the reward does not change a trace, so the scoring env keeps SPEC's).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from drone_charger_marl.constants import TRAIN_DISTRIBUTIONS
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.observation import OBSERVATIONS
from drone_charger_marl.reward import REWARD_KINDS

ENV_OPTIONS: dict[str, tuple[str, ...]] = {"reward": REWARD_KINDS, "observation": OBSERVATIONS}
"""Every env option a submission's ``env`` field may name, with its allowed values."""
ENV_DEFAULTS: dict[str, str] = {"reward": "paper", "observation": "spec"}
"""SPEC's values of the options: a submission's ``env`` lists only the options that differ."""
DEFAULT_TRAIN_DISTRIBUTION = "split"


def check_option(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    """``value`` if it is one of ``allowed``, else a ``ConfigError`` naming the option and the values."""
    if not isinstance(value, str) or value not in allowed:
        raise ConfigError(f"{name} ({value!r}) must be one of {list(allowed)}.")
    return value


def env_options(**values: str) -> dict[str, str]:
    """The options among ``values`` that differ from SPEC's defaults: a submission's ``env`` field.

    ``env_options(reward="rate", observation="spec") == {"reward": "rate"}``; unknown option names
    and values are a ``ConfigError``."""
    out = {}
    for name, value in values.items():
        if name not in ENV_OPTIONS:
            raise ConfigError(f"env option ({name!r}) is not one of {list(ENV_OPTIONS)}.")
        if check_option(name, value, ENV_OPTIONS[name]) != ENV_DEFAULTS[name]:
            out[name] = value
    return out


def training_record(policy: Any) -> dict[str, Any]:
    """``policy.training_record`` checked, with the defaults ``{"env": {}, "train_distribution":
    "split"}`` for what it does not say (or for a policy without the attribute)."""
    record = getattr(policy, "training_record", None)
    if record is None:
        record = {}
    if not isinstance(record, Mapping):
        raise ConfigError(
            f"training_record ({record!r}) of {type(policy).__name__} must be a dict with keys 'env' and "
            "'train_distribution'."
        )
    unknown = sorted(set(record) - {"env", "train_distribution"})
    if unknown:
        raise ConfigError(
            f"training_record of {type(policy).__name__} has unknown keys {unknown}; allowed: "
            "['env', 'train_distribution']."
        )
    env = record.get("env", {})
    if not isinstance(env, Mapping):
        raise ConfigError(f"training_record['env'] ({env!r}) must be a dict of option -> value.")
    distribution = record.get("train_distribution", DEFAULT_TRAIN_DISTRIBUTION)
    return {
        "env": env_options(**dict(env)),
        "train_distribution": check_option("train_distribution", distribution, TRAIN_DISTRIBUTIONS),
    }


def policy_observation(policy: Any) -> str:
    """The observation option ``policy`` acts on (``"spec"`` unless its record says otherwise)."""
    return training_record(policy)["env"].get("observation", ENV_DEFAULTS["observation"])
