"""A ``Policy`` on the two-agent env built from a deterministic joint-view act function.

Every learned baseline that acts in the paper's joint view (SPEC 7: a_dis = m a + c_k and one
continuous time) becomes a competitor through this adapter: it reads the shared state from
the drone's observation, builds the 2m joint mask from both agents' masks, and splits the
joint action back into the drone's and the charger's hybrid actions.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.common.evaluation import JointAct
from drone_charger_marl.env import CHARGER, DRONE, DroneChargerParallelEnv
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import joint_mask, split_joint


def joint_to_parallel(a_dis: int, a_con: float, m: int) -> dict[str, tuple[int, np.ndarray]]:
    """(a_dis, time) -> the two agents' actions (as ``JointEnv.to_parallel_actions``)."""
    a, ck = split_joint(int(a_dis), m)
    t = np.array([float(a_con)], dtype=np.float32)
    zero = np.zeros(1, dtype=np.float32)
    if a == 1:
        return {DRONE: (1, t), CHARGER: (ck, zero)}
    return {DRONE: (0, zero), CHARGER: (ck, t)}


class JointViewPolicy:
    """Acts on ``DroneChargerParallelEnv`` with ``act(state, joint_mask) -> (a_dis, array([time]))``.

    Args:
        act: deterministic joint-view act function (observations only: no env state is read).
        m: number of charging points of the scenario it was trained on.
    """

    def __init__(self, act: JointAct, m: int) -> None:
        self._act = act
        self.m = m

    def reset(self, env: DroneChargerParallelEnv) -> None:
        if env.m != self.m:
            raise ConfigError(
                f"env has m = {env.m} charging points; this policy was trained for m = {self.m} "
                "(use the checkpoint of the deployment's scenario)."
            )

    def act(self, observations: dict[str, np.ndarray], infos: dict[str, dict[str, Any]]) -> dict[str, Any]:
        a_dis, a_con = self._act(observations[DRONE], joint_mask(infos, self.m))
        return joint_to_parallel(a_dis, float(np.asarray(a_con).reshape(-1)[0]), self.m)
