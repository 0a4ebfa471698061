"""experiments/critic_policy.py: a run trained without select_by_critic, scored with it."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.common.evaluation import evaluate_objective
from drone_charger_marl.episodes import replay_stages, run_episode
from drone_charger_marl.standard_set import load_deployments
from experiments.critic_policy import main, write_critic_policy
from experiments.critic_selection import critic_selection, load_agent
from hadmc.config import budget_config
from hadmc.policy import HaDMCPolicy
from hadmc.trainer import train_hadmc

RECIPE = {
    "shield": True,
    "decision_features": True,
    "canonical_order": True,
    "table_code": "circle",
    "freeze_table": True,
    "row_features": True,
}


def test_the_policy_file_plays_the_last_agent_with_the_critics_choice(tmp_path, capsys) -> None:
    run = tmp_path / "run"
    train_hadmc("SR1", budget_config("smoke", 400, **RECIPE), 0, run, progress=False)
    path = write_critic_policy(run, tmp_path / "critic.pt")
    policy = HaDMCPolicy(path)
    assert policy.cfg.select_by_critic and not HaDMCPolicy(run / "policy_last.pt").cfg.select_by_critic
    assert policy.info["step"] == 400
    agent, _, _ = load_agent(run)
    deps = load_deployments("SR1", "test")[:3]
    episodes = [run_episode(policy, d) for d in deps]
    by_agent = evaluate_objective(critic_selection(agent), deps)["eval/objective"]
    assert by_agent == pytest.approx(np.mean([e.metrics["objective"] for e in episodes]), abs=1e-12)
    assert all(replay_stages(d, e.stages) == e.metrics for d, e in zip(deps, episodes, strict=True))
    main([str(run), str(tmp_path / "again.pt")])
    assert "wrote" in capsys.readouterr().out
