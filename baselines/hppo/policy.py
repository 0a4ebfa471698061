"""A trained HPPO actor as a competitor's ``Policy`` (deterministic: the mode of both heads)."""

from __future__ import annotations

import os

import numpy as np
import torch

from baselines.common.checkpoint import load_checkpoint
from baselines.common.joint_policy import JointViewPolicy
from baselines.common.time_map import TimeMap
from baselines.hppo.config import HPPOConfig
from baselines.hppo.networks import HybridActor
from baselines.hppo.train import POLICY_KIND
from drone_charger_marl.errors import CheckpointError
from drone_charger_marl.standard_set import check_scenario, load_deployments


def load_policy(scenario: str, checkpoint: str | os.PathLike[str]) -> JointViewPolicy:
    """The HPPO policy of ``checkpoint`` for ``scenario`` (checked against its sizes)."""
    scenario = check_scenario(scenario)
    data = load_checkpoint(checkpoint, (POLICY_KIND,))
    deps = load_deployments(scenario, "test")
    m = deps[0].m
    cfg = HPPOConfig.from_dict(data["config"])
    actor = HybridActor(
        int(data["obs_dim"]), 2 * int(data["m"]), cfg.hidden, cfg.init_log_std, torch.Generator()
    )
    if int(data["m"]) != m:
        raise CheckpointError(
            f"checkpoint ({str(checkpoint)!r}) was trained with m = {data['m']}; {scenario} has m = {m}."
        )
    actor.load_state_dict(data["actor"])
    actor.eval()
    times = TimeMap.from_params(m, deps[0].params)

    @torch.no_grad()
    def act(obs: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
        o = torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0)
        logits, means = actor(
            o, torch.as_tensor(mask, dtype=torch.bool).unsqueeze(0) if cfg.use_masks else None
        )
        k = int(logits[0].argmax())
        return k, np.array([times.to_time(k, float(means[0, k]))], dtype=np.float32)

    return JointViewPolicy(act, m)
