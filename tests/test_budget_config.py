"""Every learned competitor's ``budget_config`` (``baselines.common.budget``): overrides on top of the
budget's lengths, and a ConfigError, not a bare TypeError, for a field it sets itself or does not have."""

from __future__ import annotations

import functools

import pytest

from baselines import sb3_agents
from baselines.hyar import config as hyar_config
from baselines.ppo import config as ppo_config
from drone_charger_marl.errors import ConfigError
from hadmc import config as hadmc_config

BUILDERS = {
    "HaDMC": hadmc_config.budget_config,
    "HyAR": hyar_config.budget_config,
    "HPPO": functools.partial(ppo_config.budget_config, name="HPPO"),
    "PPO-Mask": functools.partial(ppo_config.budget_config, name="PPO-Mask"),
    "TD3": functools.partial(sb3_agents.budget_config, "TD3"),
    "DQN": functools.partial(sb3_agents.budget_config, "DQN"),
}


@pytest.mark.parametrize("name", BUILDERS)
def test_the_step_count_comes_from_env_steps_and_overrides_win_over_the_budget(name) -> None:
    build = BUILDERS[name]
    cfg = build("smoke", 1321, eval_every=77)
    assert (cfg.total_steps, cfg.eval_every) == (1321, 77)
    assert build("smoke", 1321).eval_every != 77  # the budget's own value, which the override replaced


@pytest.mark.parametrize("name", BUILDERS)
def test_an_override_of_the_step_count_names_the_argument_to_use(name) -> None:
    with pytest.raises(
        ConfigError,
        match=r"total_steps \(80000\) is budget_config's env_steps argument \(1321 here\); pass env_steps=80000",
    ):
        BUILDERS[name]("smoke", 1321, total_steps=80000)


@pytest.mark.parametrize("name", BUILDERS)
def test_an_unknown_field_is_named(name) -> None:
    with pytest.raises(ConfigError, match=r"overrides \['bogus'\]: \w+Config has no such field; known: \["):
        BUILDERS[name]("smoke", 1321, bogus=1)


def test_hadmcs_variant_is_its_argument() -> None:
    assert hadmc_config.budget_config("smoke", 1321, "no_aae").variant == "no_aae"
