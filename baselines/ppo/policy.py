"""A trained PPO actor as a competitor's ``Policy``: deterministic (the most likely allowed choice;
for the hybrid action the mean of the chosen Beta), acting from observations and masks only.

The policy carries its ``training_record`` (``drone_charger_marl.protocol``): the env options its
config trained with (``reward``, ``observation``, beyond SPEC's defaults) and its
``train_distribution``, which the evaluation writes into the submission and plays it with."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import torch

from baselines.common.checkpoint import load_checkpoint, one_line
from baselines.common.joint_policy import JointViewPolicy
from baselines.ppo.agent import PPOAgent
from baselines.ppo.config import PPOConfig
from baselines.ppo.networks import ActionLayout
from baselines.ppo.train import POLICY_KIND
from drone_charger_marl.env import DRONE
from drone_charger_marl.errors import CheckpointError, ConfigError
from drone_charger_marl.options import env_options
from drone_charger_marl.standard_set import check_scenario, load_deployments


class PPOPolicy(JointViewPolicy):
    """``JointViewPolicy`` of a PPO actor, with the record of how it was trained (``cfg``)."""

    def __init__(self, agent: PPOAgent, cfg: PPOConfig, obs_dim: int) -> None:
        def act(obs: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
            a_dis, times = agent.greedy(obs, mask)
            return int(a_dis[0]), times[0].astype(np.float32)

        super().__init__(act, agent.layout.m)
        self.obs_dim = obs_dim
        self.training_record = {
            "env": env_options(reward=cfg.reward, observation=cfg.observation),
            "train_distribution": cfg.train_distribution,
        }
        """SPEC v1.1 ``env`` and ``train_distribution`` of the submission (protocol.training_record)."""

    def reset(self, env: Any) -> None:
        super().reset(env)
        size = int(env.observation_space(DRONE).shape[0])
        if size != self.obs_dim:
            observation = self.training_record["env"].get("observation", "spec")
            raise ConfigError(
                f"env observations have {size} entries; this policy was trained on {self.obs_dim} "
                f"(observation={observation!r}): build the env with that observation option."
            )


def load_agent(name: str, scenario: str, checkpoint: str | os.PathLike[str]) -> PPOAgent:
    """The agent (actor and normaliser loaded; no critic or optimiser state) of a policy file."""
    return _load(name, scenario, checkpoint)[0]


def _load(name: str, scenario: str, checkpoint: str | os.PathLike[str]) -> tuple[PPOAgent, PPOConfig, int]:
    """(agent, its config, its observation length) of a policy file."""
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
    return agent, cfg, obs_dim


def load_policy(name: str, scenario: str, checkpoint: str | os.PathLike[str]) -> PPOPolicy:
    """The ``Policy`` of competitor ``name`` (HPPO / PPO-Mask) from a policy file written by ``train``."""
    return PPOPolicy(*_load(name, scenario, checkpoint))
