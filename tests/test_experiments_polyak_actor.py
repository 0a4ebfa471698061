"""experiments/polyak_actor.py: the actor against its Polyak average, on a short HaDMC run."""

from __future__ import annotations

import torch

from experiments.critic_selection import load_agent
from experiments.polyak_actor import compare, main
from hadmc.config import budget_config
from hadmc.trainer import train_hadmc


def test_both_actors_are_scored_and_the_target_actor_is_the_one_that_differs(tmp_path, capsys) -> None:
    cfg = budget_config("smoke", 300, shield=True, shield_memory=True)
    train_hadmc("SA1", cfg, 0, tmp_path, device="cpu", progress=False)
    agent, _, _ = load_agent(tmp_path)
    online, target = agent.td3.actor.state_dict(), agent.td3.actor_target.state_dict()
    assert any(not torch.equal(online[k], target[k]) for k in online)  # two different networks
    scores = compare(tmp_path)
    assert set(scores) == {"actor/heldout", "actor/test", "target/heldout", "target/test"}
    assert all(0.0 <= v < 1.0 for v in scores.values())
    main([str(tmp_path)])
    assert "test ratio" in capsys.readouterr().out
