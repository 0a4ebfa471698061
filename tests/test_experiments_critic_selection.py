"""experiments/critic_selection.py: the critic's choice of row, on a short HaDMC run."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines.common.evaluation import evaluate_objective
from drone_charger_marl.joint import JointEnv
from drone_charger_marl.standard_set import load_deployments
from experiments.critic_selection import compare, critic_selection, load_agent
from hadmc.agent import refine_mask, table_env_rows
from hadmc.config import budget_config
from hadmc.trainer import train_hadmc

ORDERS = {
    "env order": {},
    "rank order": {"decision_features": True, "canonical_order": True, "table_code": "circle"},
}


@pytest.mark.parametrize("order", ORDERS)
def test_a_critic_that_scores_the_nearest_row_best_plays_the_greedy_policy(tmp_path, order) -> None:
    cfg = budget_config("smoke", 300, shield=True, shield_memory=True, **ORDERS[order])
    train_hadmc("SA1", cfg, 0, tmp_path, device="cpu", progress=False)
    agent, scenario, _ = load_agent(tmp_path)
    assert scenario == "SA1"
    k = agent.cfg.kappa1

    def nearest_first(states, candidates):  # Q = - distance to the actor's z
        return -((candidates[:, :k] - agent.td3.actor(states)[:, :k]) ** 2).sum(dim=1, keepdim=True)

    agent.td3.critic.q1_value = nearest_first
    deps = load_deployments("SA1", "test")[:4]
    greedy = evaluate_objective(agent.greedy, deps)
    assert evaluate_objective(critic_selection(agent), deps) == greedy
    scores = compare(tmp_path)
    assert set(scores) == {"greedy", "critic"} and all(0.0 <= v < 1.0 for v in scores.values())


@pytest.mark.parametrize("order", ORDERS)
def test_the_critic_chooses_among_the_rows_the_mask_allows_in_the_tables_order(tmp_path, order) -> None:
    cfg = budget_config("smoke", 300, shield=True, **ORDERS[order])
    train_hadmc("SA2", cfg, 0, tmp_path, device="cpu", progress=False)
    agent, _, cfg = load_agent(tmp_path)
    codes = torch.as_tensor(agent.decoder.codes_np())
    score = torch.randperm(len(codes), generator=torch.Generator().manual_seed(0)).to(torch.float32)

    def preferred_rows(states, candidates):  # Q = a fixed score per table row
        rows = (candidates[:, None, : cfg.kappa1] - codes[None]).pow(2).sum(-1).argmin(dim=1)
        return score[rows].unsqueeze(1)

    agent.td3.critic.q1_value = preferred_rows
    act = critic_selection(agent)
    env = JointEnv(deployments=load_deployments("SA2", "test")[:1])
    obs, info = env.reset(seed=0)
    uneven = 0  # stages where the mask allows some charging points and not others
    for _ in range(200):
        mask = info["action_mask"]
        refined = refine_mask(cfg, agent.ranges.m, agent.shield, mask, obs)
        rows = (
            table_env_rows(cfg, agent.ranges.m, agent.shield, obs)
            if cfg.canonical_order
            else np.arange(len(codes))
        )
        allowed = np.flatnonzero(refined[rows])
        best = rows[allowed[score[allowed].argmax()]]
        uneven += bool(refined[: agent.ranges.m].any() and not refined[: agent.ranges.m].all())
        a_dis, time = act(obs, mask)
        assert a_dis == best
        obs, _, terminated, truncated, info = env.step((a_dis, time))
        if terminated or truncated:
            break
    assert uneven >= 1
