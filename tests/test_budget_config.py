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


@pytest.mark.parametrize("name", BUILDERS)
def test_every_learner_has_settings_for_every_leaderboard_budget(name) -> None:
    from drone_charger_marl.protocol import BUDGETS

    for budget in BUDGETS.values():
        assert BUILDERS[name](budget.name, budget.env_steps).total_steps == budget.env_steps


@pytest.mark.parametrize("name", ["HaDMC", "HyAR", "TD3", "DQN"])
def test_the_off_policy_learners_update_once_per_env_step_except_at_1m(name) -> None:
    """The paper's one update after every env step at every budget but ``1M``, where they collect from
    16 envs at 2 updates per 16 env steps (docs/hadmc.md and docs/baselines.md, "Budgets")."""
    from drone_charger_marl.protocol import BUDGETS

    for budget in BUDGETS.values():
        cfg = BUILDERS[name](budget.name, budget.env_steps)
        ratio = cfg.gradient_steps / (cfg.train_freq * cfg.num_envs)
        if budget.name == "1M":
            assert (cfg.num_envs, cfg.train_freq, cfg.gradient_steps) == (16, 1, 2), budget.name
        elif name == "DQN":
            assert (cfg.num_envs, ratio) == (1, 1 / 4), budget.name  # SB3's train_freq 4
        else:
            assert (cfg.num_envs, ratio) == (1, 1.0), budget.name


def test_hadmcs_cpu_config_is_the_shipped_checkpoints() -> None:
    """The update-to-data fields were added at their old behaviour: cpu's config is what it was."""
    cfg = hadmc_config.budget_config("cpu", 40_000)
    assert (cfg.num_envs, cfg.train_freq, cfg.gradient_steps) == (1, 1, 1)
    assert (
        hadmc_config.HaDMCConfig.from_dict(
            {k: v for k, v in cfg.to_dict().items() if k not in ("num_envs", "train_freq", "gradient_steps")}
        )
        == cfg
    )


@pytest.mark.parametrize(
    ("build", "field", "value", "message"),
    [
        (hadmc_config.HaDMCConfig, "lr", 0.0, r"lr \(0.0\) must be in \(0, 1\]\."),
        (hyar_config.HyARConfig, "actor_lr", "0.1", r"actor_lr \('0.1'\) must be in \(0, 1\]\."),
        (sb3_agents.TD3Config, "learning_rate", True, r"learning_rate \(True\) must be in \(0, 1\]\."),
        (hadmc_config.HaDMCConfig, "batch_size", True, r"batch_size \(True\) must be a positive integer\."),
        (hyar_config.HyARConfig, "batch_size", 0, r"batch_size \(0\) must be an integer >= 1\."),
        (sb3_agents.TD3Config, "hidden", (64, 0), r"hidden \(\(64, 0\)\) must be a non-empty tuple"),
        (hadmc_config.HaDMCConfig, "target_noise", -1.0, r"target_noise \(-1.0\) must be >= 0\."),
        (sb3_agents.TD3Config, "action_noise", -1.0, r"action_noise \(-1.0\) must be a number >= 0\."),
        (ppo_config.PPOConfig, "lr", True, r"lr \(True\) must be in \(0, 1\]\."),
    ],
)
def test_the_configs_share_one_validator(build, field, value, message) -> None:
    """``baselines.common.validate``: a bad field is a ConfigError naming it, its value and the rule
    (a string or a bool is refused where a number is asked for, not a TypeError)."""
    with pytest.raises(ConfigError, match=message):
        build(**{field: value})


def test_hyar_configs_saved_before_the_deleted_fields_still_load() -> None:
    """``relabel`` and ``use_masks`` were deleted (no registered competitor turned them off): a saved
    config holding them at True reads as today's, one holding False is refused, naming the field;
    the shipped HyAR policies, written before, still load."""
    from leaderboard.competitors import get_competitor

    today = hyar_config.budget_config("cpu", 40_000)
    saved = today.to_dict() | {"relabel": True, "use_masks": True}
    assert hyar_config.HyARConfig.from_dict(saved) == today
    with pytest.raises(ConfigError, match=r"relabel \(False\) was deleted"):
        hyar_config.HyARConfig.from_dict(saved | {"relabel": False})
    hyar = get_competitor("HyAR")
    assert hyar.make_policy("SA1", hyar.reference_checkpoint("SA1")) is not None
