"""A trained HyAR actor + representation as a competitor's ``Policy`` (no exploration noise)."""

from __future__ import annotations

import os

import numpy as np
import torch

from baselines.common.checkpoint import one_line
from baselines.common.joint_policy import JointViewPolicy
from baselines.common.seeding import make_generators
from baselines.common.time_map import TimeMap
from baselines.hyar.agent import HyARAgent
from baselines.hyar.config import HyARConfig
from baselines.hyar.train import VAE_TRAINING_ONLY, load_policy_state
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
    try:
        agent.td3.actor.load_state_dict(data["actor"])
        # files before VAE_TRAINING_ONLY was left out still hold the encoder and dynamics head
        missing, unexpected = agent.vae.load_state_dict(data["vae"], strict=False)
        if unexpected or any(not k.startswith(VAE_TRAINING_ONLY) for k in missing):
            raise KeyError(f"representation weights missing {missing} or unexpected {unexpected}")
        agent.low.copy_(data["low"])
        agent.high.copy_(data["high"])
    except (KeyError, TypeError, RuntimeError, ValueError) as e:
        raise CheckpointError(f"policy checkpoint ({str(checkpoint)!r}) is malformed: {one_line(e)}") from e

    def act(obs: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
        return agent.greedy(obs, mask)

    return JointViewPolicy(act, m)
