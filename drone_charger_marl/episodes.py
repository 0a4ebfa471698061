"""Run a policy for one episode and record its stage trace; replay a trace.

A trace is the list of applied stage actions ``{"drone_0": [a, tau], "charger_0":
[c_k, tau~]}`` (SPEC 8). Replaying it on the deployment with the reference simulator
reproduces every metric, which is how submissions are verified.

A competitor that declares knowledge ``"none"`` (``leaderboard.competitors.KNOWLEDGE``) is run
with ``observation_only=True``: its policy's ``reset`` gets an ``ObservationOnlyEnv``, never the
env, its simulator or its deployment, and ``act`` gets observations and plain-data infos.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol

import numpy as np

from drone_charger_marl.deployment import Deployment
from drone_charger_marl.env import CHARGER, DRONE, DroneChargerParallelEnv
from drone_charger_marl.errors import ConfigError, InvalidActionError, KnowledgeError
from drone_charger_marl.options import policy_observation
from drone_charger_marl.simulator import Simulator
from drone_charger_marl.spaces import parse_hybrid

Actions = dict[str, Any]


class Policy(Protocol):
    """What every competitor's policy implements.

    ``reset`` is called after each ``env.reset`` with the env (heuristics and oracles may read
    ``env.deployment`` and ``env.sim``), or, for a competitor of knowledge ``"none"``, with an
    ``ObservationOnlyEnv`` that holds the sizes and spaces only.
    ``act`` returns the joint action, or ``None`` to give up (the episode then counts as a
    failure with objective 0).
    """

    def reset(self, env: DroneChargerParallelEnv | ObservationOnlyEnv) -> None: ...

    def act(
        self, observations: dict[str, np.ndarray], infos: dict[str, dict[str, Any]]
    ) -> Actions | None: ...


VIEW_ATTRIBUTES = ("m", "n", "scenario", "agents", "possible_agents", "observation_space", "action_space")
"""What ``ObservationOnlyEnv`` exposes: the sizes, the agents and the spaces."""


class ObservationOnlyEnv:
    """The env as a competitor of knowledge ``"none"`` sees it at ``reset``.

    It exposes ``VIEW_ATTRIBUTES`` only: ``m``, ``n``, ``scenario`` (``None`` when the env's
    deployments mix scenarios), ``agents``, ``possible_agents``, ``observation_space(agent)``
    and ``action_space(agent)``. Reading anything else (``sim``, ``deployment``, ``unwrapped``,
    ``np_random``, ``state()``, ...) raises ``KnowledgeError``; so does setting an attribute.
    It guards against undeclared reads; it is not a sandbox against deliberate ones.
    """

    __slots__ = ("_ObservationOnlyEnv__env", "_ObservationOnlyEnv__scenario")

    def __init__(self, env: DroneChargerParallelEnv) -> None:
        object.__setattr__(self, "_ObservationOnlyEnv__env", env)
        scenario = getattr(env, "scenario", None)
        if scenario is None:
            names = {d.scenario for d in getattr(env, "deployments", ())}
            scenario = names.pop() if len(names) == 1 else None
        object.__setattr__(self, "_ObservationOnlyEnv__scenario", scenario)

    @property
    def m(self) -> int:
        return int(self.__env.m)

    @property
    def n(self) -> int:
        return int(self.__env.n)

    @property
    def scenario(self) -> str | None:
        return self.__scenario

    @property
    def agents(self) -> list[str]:
        return list(self.__env.agents)

    @property
    def possible_agents(self) -> list[str]:
        return list(self.__env.possible_agents)

    def observation_space(self, agent: str) -> Any:
        return self.__env.observation_space(agent)

    def action_space(self, agent: str) -> Any:
        return self.__env.action_space(agent)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") and name.endswith("__"):  # Python's own protocol probes
            raise AttributeError(name)
        raise KnowledgeError(_refusal(f"env.{name}"))

    def __setattr__(self, name: str, value: Any) -> None:
        raise KnowledgeError(_refusal(f"setting env.{name}"))

    def __delattr__(self, name: str) -> None:
        raise KnowledgeError(_refusal(f"deleting env.{name}"))

    def __repr__(self) -> str:
        return f"ObservationOnlyEnv(n={self.n}, m={self.m}, scenario={self.scenario!r})"


def _refusal(what: str) -> str:
    return (
        "competitor declared knowledge 'none': its policy may read observations, infos and action masks "
        f"only, not {what} (the env view at reset holds {', '.join(VIEW_ATTRIBUTES)}); a policy that "
        "needs more declares the class it uses ('features', 'rules', 'lookahead' or 'oracle')."
    )


_PLAIN = (type(None), bool, int, float, str, np.generic)


def check_plain_infos(infos: Any, where: str = "infos") -> None:
    """Refuse (``KnowledgeError``) infos that hold anything but plain data: numbers, strings,
    numeric arrays and containers of them. What the env hands ``act`` can carry no simulator."""
    if isinstance(infos, _PLAIN):
        return
    if isinstance(infos, np.ndarray):
        if infos.dtype.kind in "biuf":
            return
    elif isinstance(infos, dict):
        for k, v in infos.items():
            check_plain_infos(v, f"{where}[{k!r}]")
        return
    elif isinstance(infos, (list, tuple)):
        for i, v in enumerate(infos):
            check_plain_infos(v, f"{where}[{i}]")
        return
    raise KnowledgeError(
        f"{where} holds a {type(infos).__name__}; a policy of knowledge 'none' is handed plain data only "
        "(numbers, strings, numeric arrays)."
    )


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
    observation_only: bool = False,
) -> EpisodeRecord:
    """Play one episode of ``policy`` on ``deployment`` and record the applied actions.

    ``observation_only`` (for competitors of knowledge ``"none"``): ``policy.reset`` gets an
    ``ObservationOnlyEnv`` instead of ``env``, and every infos dict handed to ``act`` is checked
    to hold plain data only; a policy that reads more raises ``KnowledgeError``.

    The env is built with the observation option the policy was trained with
    (``options.training_record``); an ``env`` given with another one is a ``ConfigError``. Its
    reward stays SPEC's: rewards do not change a trace, and the metrics are the objective's.
    """
    observation = policy_observation(policy)
    if env is None:
        env = DroneChargerParallelEnv(deployment=deployment, observation=observation)
    elif getattr(env, "observation", "spec") != observation:
        raise ConfigError(
            f"env observation ({getattr(env, 'observation', 'spec')!r}) is not the one the policy was trained "
            f"with ({observation!r}); build the env with observation={observation!r}."
        )
    obs, infos = env.reset(seed=seed, options={"deployment": deployment})
    policy.reset(ObservationOnlyEnv(env) if observation_only else env)
    stages: list[dict[str, list[float]]] = []
    while env.agents:
        if observation_only:
            check_plain_infos(infos)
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
