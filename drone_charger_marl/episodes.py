"""Run a policy for one episode and record its stage trace; replay a trace.

A trace is the list of applied stage actions ``{"drone_0": [a, tau], "charger_0":
[c_k, tau~]}`` (SPEC 8). Replaying it on the deployment with the reference simulator
reproduces every metric, which is how submissions are verified.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol

import numpy as np

from drone_charger_marl.deployment import Deployment
from drone_charger_marl.env import CHARGER, DRONE, DroneChargerParallelEnv
from drone_charger_marl.errors import InvalidActionError
from drone_charger_marl.simulator import Simulator
from drone_charger_marl.spaces import parse_hybrid

Actions = dict[str, Any]


class Policy(Protocol):
    """What every competitor's policy implements.

    ``reset`` is called after each ``env.reset`` (heuristics and oracles may read
    ``env.deployment`` and ``env.sim``; learned policies should use observations only).
    ``act`` returns the joint action, or ``None`` to give up (the episode then counts as a
    failure with objective 0).
    """

    def reset(self, env: DroneChargerParallelEnv) -> None: ...

    def act(
        self, observations: dict[str, np.ndarray], infos: dict[str, dict[str, Any]]
    ) -> Actions | None: ...


@dataclasses.dataclass
class EpisodeRecord:
    deployment_id: str
    stages: list[dict[str, list[float]]]
    metrics: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {"deployment_id": self.deployment_id, "stages": self.stages, "metrics": self.metrics}


def run_episode(
    policy: Policy,
    deployment: Deployment,
    *,
    seed: int | None = None,
    env: DroneChargerParallelEnv | None = None,
) -> EpisodeRecord:
    """Play one episode of ``policy`` on ``deployment`` and record the applied actions."""
    if env is None:
        env = DroneChargerParallelEnv(deployment=deployment)
    obs, infos = env.reset(seed=seed, options={"deployment": deployment})
    policy.reset(env)
    stages: list[dict[str, list[float]]] = []
    while env.agents:
        actions = policy.act(obs, infos)
        if actions is None:
            break
        obs, _, _, _, infos = env.step(actions)
        stages.append(
            {
                agent: [int(v[0]), float(v[1])]
                for agent, v in (
                    (DRONE, infos[DRONE]["applied_action"]),
                    (CHARGER, infos[CHARGER]["applied_action"]),
                )
            }
        )
    return EpisodeRecord(deployment.id, stages, final_metrics(env.sim))


def final_metrics(sim: Simulator) -> dict[str, Any]:
    """Metrics of an episode, finished or abandoned (an abandoned one is a failure)."""
    metrics = sim.metrics()
    metrics["failure"] = sim.failure if sim.finished else "abandoned"
    return metrics


def replay_stages(deployment: Deployment, stages: Any, sim: Simulator | None = None) -> dict[str, Any]:
    """Replay a stage trace on ``deployment``; the recomputed metrics.

    Raises ``InvalidActionError`` naming the stage for a malformed stage or for stages
    after the episode ended.
    """
    if not isinstance(stages, list):
        raise InvalidActionError(f"stages ({type(stages).__name__}) must be a list of stage actions.")
    sim = sim if sim is not None else Simulator(deployment)
    sim.reset()
    for k, stage in enumerate(stages):
        if sim.finished:
            raise InvalidActionError(f"stage {k}: the episode already ended after stage {k - 1}.")
        if not isinstance(stage, dict) or set(stage) != {DRONE, CHARGER}:
            raise InvalidActionError(
                f"stage {k} ({stage!r}) must be an object with keys {DRONE!r}, {CHARGER!r}."
            )
        try:
            a, tau = parse_hybrid(stage[DRONE], 2, DRONE)
            ck, tau_c = parse_hybrid(stage[CHARGER], sim.m, CHARGER)
        except (ValueError, TypeError) as e:
            raise InvalidActionError(f"stage {k}: {e}") from e
        sim.step(a, tau, ck, tau_c)
    return final_metrics(sim)
