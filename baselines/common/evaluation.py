"""Evaluation of a joint-view policy: the benchmark objective on a list of deployments."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from drone_charger_marl.deployment import Deployment
from drone_charger_marl.joint import JointEnv

JointAct = Callable[[np.ndarray, np.ndarray], tuple[int, np.ndarray]]
"""(observation, joint action mask) -> (a_dis, array([a_con])), deterministic."""


def evaluate_objective(
    act: JointAct, deployments: Sequence[Deployment], observation: str = "spec"
) -> dict[str, float]:
    """One greedy episode per deployment; mean objective, success rate, mean return, under ``eval/``.
    ``observation``: the env option the policy acts on (``"spec"`` or ``"relative"``)."""
    env = JointEnv(deployments=list(deployments), observation=observation)
    objectives, successes, returns = [], [], []
    for d in deployments:
        obs, info = env.reset(options={"deployment": d})
        ret, metrics = 0.0, None
        while metrics is None:
            obs, reward, term, trunc, info = env.step(act(obs, info["action_mask"]))
            ret += reward
            if term or trunc:
                metrics = info["metrics"]
        objectives.append(metrics["objective"])
        successes.append(float(metrics["success"]))
        returns.append(ret)
    out: dict[str, Any] = {
        "eval/objective": float(np.mean(objectives)),
        "eval/success_rate": float(np.mean(successes)),
        "eval/return": float(np.mean(returns)),
    }
    return out
