"""A trained PPO actor as a competitor's ``Policy``: deterministic (the most likely allowed choice;
for the hybrid action the mean of the chosen Beta), acting from observations and masks only."""

from __future__ import annotations

import os

import numpy as np
import torch

from baselines.common.checkpoint import load_checkpoint, one_line
from baselines.common.joint_policy import JointViewPolicy
from baselines.ppo.agent import PPOAgent
from baselines.ppo.config import PPOConfig
from baselines.ppo.networks import ActionLayout
from baselines.ppo.train import POLICY_KIND
from drone_charger_marl.errors import CheckpointError, ConfigError
from drone_charger_marl.standard_set import check_scenario, load_deployments


def load_agent(name: str, scenario: str, checkpoint: str | os.PathLike[str]) -> PPOAgent:
    """The agent (actor and normaliser loaded; no critic or optimiser state) of a policy file."""
    scenario = check_scenario(scenario)
    path = str(checkpoint)
    data = load_checkpoint(checkpoint, (POLICY_KIND,))
    if data.get("competitor") != name:
        raise CheckpointError(
            f"policy checkpoint ({path!r}) is a {data.get('competitor')!r} policy; expected {name}."
        )
    deps = load_deployments(scenario, "test")
    m = deps[0].m
    try:
        cfg = PPOConfig.from_dict(data["config"])
        trained_m, obs_dim = int(data["m"]), int(data["obs_dim"])
    except (KeyError, TypeError, ValueError, ConfigError) as e:
        raise CheckpointError(f"policy checkpoint ({path!r}) is malformed: {one_line(e)}") from e
    if trained_m != m:
        raise CheckpointError(
            f"policy checkpoint ({path!r}) was trained with m = {trained_m} ({data.get('scenario')}); "
            f"{scenario} has m = {m}."
        )
    agent = PPOAgent(obs_dim, ActionLayout.from_config(cfg, m, deps[0].params), cfg, torch.Generator())
    try:
        agent.actor.load_state_dict(data["actor"])
        agent.normalizer.load_state_dict(data["obs_norm"])
    except (KeyError, RuntimeError, TypeError) as e:
        raise CheckpointError(
            f"policy checkpoint ({path!r}) does not fit {name}'s actor: {one_line(e)}"
        ) from e
    agent.actor.eval()
    return agent


def load_policy(name: str, scenario: str, checkpoint: str | os.PathLike[str]) -> JointViewPolicy:
    """The ``Policy`` of competitor ``name`` (HPPO / PPO-Mask) from a policy file written by ``train``."""
    agent = load_agent(name, scenario, checkpoint)

    def act(obs: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
        a_dis, times = agent.greedy(obs, mask)
        return int(a_dis[0]), times[0].astype(np.float32)

    return JointViewPolicy(act, agent.layout.m)
