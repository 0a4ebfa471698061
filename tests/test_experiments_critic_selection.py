"""experiments/critic_selection.py: the critic's choice of row, on a short HaDMC run."""

from __future__ import annotations

from baselines.common.evaluation import evaluate_objective
from drone_charger_marl.standard_set import load_deployments
from experiments.critic_selection import compare, critic_selection, load_agent
from hadmc.config import budget_config
from hadmc.trainer import train_hadmc


def test_a_critic_that_scores_the_nearest_row_best_plays_the_greedy_policy(tmp_path) -> None:
    cfg = budget_config("smoke", 300, shield=True, shield_memory=True)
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
