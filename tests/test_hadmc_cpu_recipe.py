"""HaDMC's ``cpu`` recipe: what ``--budget cpu`` trains, and that the shipped checkpoints were trained by it."""

from __future__ import annotations

import dataclasses

import pytest

from baselines.common.checkpoint import load_checkpoint
from drone_charger_marl import constants as C
from drone_charger_marl.errors import ConfigError
from hadmc.competitor import reference_checkpoint
from hadmc.config import BUDGET_LENGTHS, CPU_RECIPE, VARIANTS, HaDMCConfig, budget_config
from hadmc.policy import POLICY_KIND
from leaderboard.competitors import BUDGETS

CPU_STEPS = BUDGETS["cpu"].env_steps


def test_the_cpu_budget_trains_hadmc_with_the_recipe_and_the_ablations_without_it():
    full = budget_config("cpu", CPU_STEPS, "full")
    for name, value in {**BUDGET_LENGTHS["cpu"], **CPU_RECIPE}.items():
        assert getattr(full, name) == value, name
    for variant in ("no_aae", "no_ml"):
        ablation = budget_config("cpu", CPU_STEPS, variant)
        assert not ablation.select_by_critic and not ablation.row_features and ablation.reward != "sparse"
        for name, value in BUDGET_LENGTHS["cpu"].items():
            assert getattr(ablation, name) == value, name
    # recipe=False: the plain preset, for the studies made on it
    plain = budget_config("cpu", CPU_STEPS, "full", recipe=False)
    assert dataclasses.replace(plain, variant="no_ml") == budget_config("cpu", CPU_STEPS, "no_ml")
    # the recipe is only at the cpu budget
    assert not budget_config("paper", 10, "full").select_by_critic
    assert not budget_config("smoke", 10, "full").select_by_critic


def test_an_override_replaces_a_recipe_field_and_the_config_checks_still_run():
    cfg = budget_config("cpu", CPU_STEPS, "full", select_by_critic=False, actor_lr=3e-4)
    assert not cfg.select_by_critic and cfg.actor_lr == 3e-4 and cfg.row_features
    # row_features needs freeze_table: switching one off without the other is refused
    with pytest.raises(ConfigError, match="row_features"):
        budget_config("cpu", CPU_STEPS, "full", freeze_table=False)


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_shipped_checkpoint_was_trained_by_its_variants_cpu_config(variant):
    """`dcmarl reproduce --budget cpu` retrains what ships: the stored config is the budget's."""
    expected = budget_config("cpu", CPU_STEPS, variant)
    shipped = [s for s in C.SCENARIOS if reference_checkpoint(variant, s) is not None]
    assert shipped == list(C.SCENARIOS)
    for scenario in shipped:
        data = load_checkpoint(reference_checkpoint(variant, scenario), (POLICY_KIND,))
        assert data["scenario"] == scenario
        assert HaDMCConfig.from_dict(data["config"]) == expected, scenario


@pytest.mark.slow
def test_training_at_the_cpu_budget_reproduces_the_shipped_sa1_checkpoint_bit_for_bit(tmp_path):
    """The shipped checkpoint is what the command trains: ``dcmarl train HaDMC --scenario SA1
    --budget cpu --seed 0 --threads 2`` (about 10 min on a 2-core machine) gives its weights."""
    import torch

    from hadmc.trainer import train_hadmc

    try:
        result = train_hadmc(
            "SA1", budget_config("cpu", CPU_STEPS), 0, tmp_path, device="cpu", progress=False, threads=2
        )
    finally:
        torch.set_num_threads(1)  # what the rest of the suite runs on
    ours = load_checkpoint(result.policy_path, (POLICY_KIND,))
    shipped = load_checkpoint(reference_checkpoint("full", "SA1"), (POLICY_KIND,))
    # The latent box (decoder.latent_low/high: percentiles of the encoder's codes of 20,000 rows,
    # computed once after pre-training) can differ in its last bits between CPUs: 1.7e-6 was
    # measured between the machine that trained the shipped file and another of this kind, every
    # weight equal. Under the recipe a_con is fixed, so the box acts on no decision (the episodes
    # were the same); every weight is still compared bit for bit.
    box = {"latent_low", "latent_high"}
    for part in ("actor", "decoder", "critic"):  # the shipped critic holds Q1 only
        exact = [k for k in shipped[part] if k not in box]
        assert all(torch.equal(ours[part][k], shipped[part][k]) for k in exact), part
    for k in box:
        assert torch.allclose(ours["decoder"][k], shipped["decoder"][k], rtol=0, atol=1e-5), k
