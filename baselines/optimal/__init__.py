"""OPT: the certified optimal schedule of a deployment (an oracle: it reads the whole deployment).

``solve(deployment)`` runs Dinkelbach's method on the exact leg DP (``dp.py``), turns the
optimal legs into env actions (``schedule.py``), replays them in the reference simulator and
checks that the replayed objective is the one the DP certified. ``OPTPolicy`` plays that
schedule on the live env. ``milp.py`` is an independent formulation used to cross-check.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from baselines.optimal.dp import DPResult, SolverError, solve_legs
from baselines.optimal.model import Leg, Model
from baselines.optimal.schedule import legs_to_stages
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.env import CHARGER, DRONE, DroneChargerParallelEnv
from drone_charger_marl.episodes import replay_stages

REPLAY_TOLERANCE = 1e-9
"""Relative agreement required between the DP's ratio and the simulator's replay (SPEC 8)."""

__all__ = ["Leg", "OPTPolicy", "Solution", "SolverError", "solve"]


@dataclasses.dataclass(frozen=True)
class Solution:
    """The optimum of one deployment."""

    schedule: list[dict[str, list[float]]]
    """SPEC 8 stage dicts {"drone_0": [a, tau], "charger_0": [c_k, tau~]}."""
    objective: float
    """u(E) / t(E) of ``schedule`` as the reference simulator replays it."""
    gap: float
    """Dinkelbach certificate: max over all schedules of U - objective * t (0 = optimal)."""
    iterations: int
    """Dinkelbach rounds (DP passes)."""
    legs: tuple[Leg, ...]
    metrics: dict[str, Any]
    """The replay's full metrics (time split, charging stops, ...)."""


def solve(deployment: Deployment) -> Solution:
    """Certified optimal schedule of ``deployment``.

    Raises:
        SolverError: no feasible schedule, a tour that fits in one battery (see
            docs/optimal.md), or a replay that disagrees with the DP (a bug).
    """
    if not isinstance(deployment, Deployment):
        raise TypeError(f"deployment ({type(deployment).__name__}) must be a Deployment.")
    model = Model(deployment)
    result: DPResult = solve_legs(model)
    stages = legs_to_stages(model, result.legs)
    metrics = replay_stages(deployment, stages)
    objective = float(metrics["objective"])
    if not metrics["success"] or abs(objective - result.ratio) > REPLAY_TOLERANCE * result.ratio:
        raise SolverError(
            f"deployment {deployment.id!r}: replayed objective {objective!r} (success {metrics['success']}, "
            f"failure {metrics.get('failure')!r}) differs from the certified {result.ratio!r}."
        )
    return Solution(stages, objective, result.gap, result.iterations, result.legs, metrics)


class OPTPolicy:
    """Plays the optimal schedule of ``env.deployment`` (solved at each reset, cached by id)."""

    name = "OPT"

    def __init__(self) -> None:
        self._cache: dict[str, Solution] = {}
        self._stages: list[dict[str, list[float]]] = []
        self._next = 0

    def reset(self, env: DroneChargerParallelEnv) -> None:
        d = env.deployment
        if d.id not in self._cache:
            self._cache[d.id] = solve(d)
        self._stages = self._cache[d.id].schedule
        self._next = 0

    def act(self, observations: Any, infos: Any) -> dict[str, Any] | None:
        if self._next >= len(self._stages):
            return None
        stage = self._stages[self._next]
        self._next += 1
        (a, tau), (ck, tau_c) = stage[DRONE], stage[CHARGER]
        return {DRONE: (int(a), np.array([tau])), CHARGER: (int(ck), np.array([tau_c]))}
