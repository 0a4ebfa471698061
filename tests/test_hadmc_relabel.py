"""``relabel_latent``: the z stored for the critic stands for the joint action the env executed."""

from __future__ import annotations

import numpy as np
import pytest

from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import JointEnv
from drone_charger_marl.standard_set import load_deployments
from experiments.critic_selection import load_agent
from hadmc.agent import table_env_rows
from hadmc.config import HaDMCConfig, budget_config
from hadmc.decoder import nearest_action
from hadmc.trainer import train_hadmc

ORDERS = {
    "env order": {},
    "rank order": {"decision_features": True, "canonical_order": True, "table_code": "circle"},
}


@pytest.mark.parametrize("mode", ["inconsistent", "always"])
@pytest.mark.parametrize("order", ORDERS)
def test_the_stored_z_decodes_to_the_executed_row(tmp_path, mode, order) -> None:
    cfg = budget_config("smoke", 300, shield=True, shield_memory=True, relabel_latent=mode, **ORDERS[order])
    train_hadmc("SA2", cfg, 0, tmp_path, device="cpu", progress=False)
    agent, _, cfg = load_agent(tmp_path)
    assert cfg.relabel_latent == mode
    k, codes = cfg.kappa1, agent.decoder.codes_np()
    env = JointEnv(deployments=load_deployments("SA2", "test")[:2])
    obs, info = env.reset(seed=0)
    relabelled = kept = 0
    for _ in range(300):
        (a_dis, time), stored = agent.explore(obs, info["action_mask"])
        rows = (
            table_env_rows(cfg, agent.ranges.m, agent.shield, obs)
            if cfg.canonical_order
            else np.arange(len(codes))
        )
        row = int(np.flatnonzero(rows == a_dis)[0])
        z = stored[:k].astype(np.float64)
        assert nearest_action(z, codes, None) == row
        is_code = bool(np.allclose(z, codes[row].astype(np.float32)))
        relabelled, kept = relabelled + is_code, kept + (not is_code)
        obs, _, terminated, truncated, info = env.step((a_dis, time))
        if terminated or truncated:
            obs, info = env.reset()
    assert relabelled >= 1  # the masks do make the executed row differ from z's nearest
    if mode == "always":
        assert kept == 0
    else:
        assert kept >= 1


def test_an_unknown_relabel_mode_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"relabel_latent \('sometimes'\) must be one of"):
        HaDMCConfig(relabel_latent="sometimes")
