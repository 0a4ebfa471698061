"""experiments/executed_rows.py: the stages where the mask, not the actor's z, picks the row."""

from __future__ import annotations

import numpy as np
import pytest

import hadmc.agent
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.standard_set import load_deployments
from experiments.critic_selection import load_agent
from experiments.executed_rows import main, overridden_stages
from hadmc.config import budget_config
from hadmc.trainer import train_hadmc

RANK_ORDER = {"decision_features": True, "canonical_order": True, "table_code": "circle"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    train_hadmc(
        "SA2", budget_config("smoke", 300, shield=True, **RANK_ORDER), 0, out, device="cpu", progress=False
    )
    return out


@pytest.mark.parametrize("explore", [False, True])
def test_the_shield_overrides_some_stages_and_without_masks_none(run, monkeypatch, explore) -> None:
    agent, _, _ = load_agent(run)
    deps = load_deployments("SA2", "test")[:2]
    overridden, stages = overridden_stages(agent, deps, explore)
    assert 1 <= overridden < stages
    # every row allowed: the executed row is z's nearest, read in the table's rank order
    monkeypatch.setattr(hadmc.agent, "refine_mask", lambda cfg, m, shield, mask, *rest: np.ones_like(mask))
    overridden, stages = overridden_stages(agent, deps, explore)
    assert overridden == 0 and stages > 0


def test_explore_refuses_relabelled_runs_and_the_command_prints_the_share(run, tmp_path, capsys) -> None:
    main([str(run), "--split", "test"])
    assert "stages (" in capsys.readouterr().out
    out = tmp_path / "relabelled"
    cfg = budget_config("smoke", 200, shield=True, relabel_latent="inconsistent")
    train_hadmc("SA1", cfg, 0, out, device="cpu", progress=False)
    agent, _, _ = load_agent(out)
    with pytest.raises(ConfigError, match=r"relabel_latent \('inconsistent'\)"):
        overridden_stages(agent, load_deployments("SA1", "test")[:1], explore=True)
