"""A trained HyAR actor + representation as a competitor's ``Policy`` (no exploration noise)."""

from __future__ import annotations

import os

import numpy as np
import torch

from baselines.common.joint_policy import JointViewPolicy
from baselines.common.seeding import make_generators
from baselines.common.time_map import TimeMap
from baselines.hyar.agent import HyARAgent
from baselines.hyar.config import HyARConfig
from baselines.hyar.train import load_policy_state
from drone_charger_marl.errors import CheckpointError
from drone_charger_marl.standard_set import check_scenario, load_deployments


def load_policy(scenario: str, checkpoint: str | os.PathLike[str]) -> JointViewPolicy:
    """The HyAR policy of ``checkpoint`` for ``scenario`` (checked against its sizes)."""
    scenario = check_scenario(scenario)
    data = load_policy_state(checkpoint)
    deps = load_deployments(scenario, "test")
    m = deps[0].m
    if int(data["m"]) != m:
        raise CheckpointError(
            f"checkpoint ({str(checkpoint)!r}) was trained with m = {data['m']}; {scenario} has m = {m}."
        )
    cfg = HyARConfig.from_dict(data["config"])
    agent = HyARAgent(
        cfg,
        int(data["obs_dim"]),
        TimeMap.from_params(m, deps[0].params),
        make_generators(0),
        torch.device("cpu"),
    )
    agent.td3.actor.load_state_dict(data["actor"])
    agent.vae.load_state_dict(data["vae"])
    agent.low.copy_(data["low"])
    agent.high.copy_(data["high"])

    def act(obs: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
        return agent.greedy(obs, mask)

    return JointViewPolicy(act, m)
