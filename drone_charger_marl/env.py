"""The two-agent PettingZoo ParallelEnv (implementation of ``drone_charger_v1``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from drone_charger_marl.deployment import Deployment, check_feasible
from drone_charger_marl.errors import ConfigError, InvalidActionError
from drone_charger_marl.observation import ObservationEncoder, check_observation, observation_space
from drone_charger_marl.reward import RewardConfig, check_rate
from drone_charger_marl.simulator import Simulator, StageResult
from drone_charger_marl.spaces import _short, charger_action_space, drone_action_space, parse_hybrid

DRONE = "drone_0"
CHARGER = "charger_0"
AGENTS = (DRONE, CHARGER)
RENDER_MODES = ("human", "rgb_array", "ansi")


def resolve_deployments(
    deployment: Deployment | str | None = None,
    scenario: str | None = None,
    split: str = "train",
    deployments: Sequence[Deployment] | None = None,
) -> list[Deployment]:
    """The deployments an env draws from: exactly one of the three sources."""
    # imported here, not at the top: ``import drone_charger_marl`` then does not load standard_set, so
    # ``python -m drone_charger_marl.standard_set --check`` runs without runpy's RuntimeWarning
    from drone_charger_marl import standard_set

    given = [x is not None for x in (deployment, scenario, deployments)]
    if sum(given) != 1:
        raise ConfigError(
            "give exactly one of deployment=, scenario= (with split=) or deployments=; "
            f"got deployment={_short(deployment)}, scenario={_short(scenario)}, deployments="
            f"{'<list>' if deployments is not None else None}."
        )
    if deployment is not None:
        if isinstance(deployment, str):
            deployment = standard_set.get_deployment(deployment)
        if not isinstance(deployment, Deployment):
            raise ConfigError(f"deployment ({_short(deployment)}) must be a Deployment or a standard id.")
        return [deployment]
    if scenario is not None:
        for name, value in (("scenario", scenario), ("split", split)):
            if not isinstance(value, str):  # a list would reach a dict lookup: TypeError, unhashable
                raise ConfigError(f"{name} ({_short(value)}) must be a string, e.g. 'SA1' and 'train'.")
        return standard_set.load_deployments(scenario, standard_set.check_split(split))
    if isinstance(deployments, (str, bytes, dict, Deployment)):  # iterable, but not a sequence of them
        out = []
    else:
        try:
            out = list(deployments)
        except TypeError:
            out = []
    if not out or not all(isinstance(d, Deployment) for d in out):
        raise ConfigError(f"deployments= ({_short(deployments)}) must be a non-empty sequence of Deployment.")
    sizes = {(d.n, d.m) for d in out}
    if len(sizes) != 1:
        raise ConfigError(f"deployments= must share one (n, m) so spaces are fixed; got {sorted(sizes)}.")
    return out


def resolve_reward(reward: Any, reward_config: Any) -> RewardConfig:
    """The env's ``RewardConfig``: ``reward_config`` when given (a ``RewardConfig``, else a
    ``ConfigError``: a string there would only fail at the first step), else ``RewardConfig(kind=reward)``."""
    if reward_config is None:
        return RewardConfig(kind=reward)
    if not isinstance(reward_config, RewardConfig):
        raise ConfigError(
            f"reward_config ({_short(reward_config)}) must be a RewardConfig or None "
            "(reward='paper' | 'sparse' | ... names a kind)."
        )
    return reward_config


SEED_LIMIT = 2**32
"""``reset(seed=...)`` takes an integer in [0, SEED_LIMIT) (numpy integers too), never a bool."""


def check_seed(seed: Any, field: str = "seed") -> int:
    """``seed`` as a Python int; a bool, a non-integer or one outside [0, 2**32) is a ``ConfigError``."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ConfigError(f"{field} ({_short(seed)}) must be an integer in [0, 2**32) or None, not a bool.")
    if not 0 <= int(seed) < SEED_LIMIT:
        raise ConfigError(f"{field} ({_short(seed)}) must be an integer in [0, 2**32).")
    return int(seed)


class DroneChargerParallelEnv(ParallelEnv):
    """A drone observes PoIs in a fixed order; a mobile charger on the ground recharges it.

    ## Description
    Benchmark v1 of ``drone-charger-marl`` (SPEC.md). Each step is one *stage*: the drone
    either flies to the next PoI and observes it, or flies to the charging point the
    charger picks, where the charger (travelling at 10 while the drone flies at 25) meets it
    and charges it. The task is to observe all PoIs and return to the depot with the most
    observation utility per unit of time, u(E)/t(E), never running the battery out.

    ## Action Space
    ``drone_0``: ``Tuple(Discrete(2), Box(4, 8, (1,)))``, ``(a, tau)``: ``a = 1`` flies to
    the next PoI and observes it for ``tau`` (clipped to [tau_min, tau_max] of that PoI;
    once all PoIs are done it flies home and ends, tau ignored); ``a = 0`` flies to the
    charging point the charger chooses. ``charger_0``: ``Tuple(Discrete(m), Box(0, 10,
    (1,)))``, ``(c_k, tau~)``: the charging point to be at next and the charging time if
    the drone comes (clipped to [0, (e - e_k)/gamma_c]). Applied values are in
    ``info[agent]["applied_action"]``. Malformed actions (NaN, inf, wrong type/shape,
    discrete part out of range) raise ``ValueError``/``TypeError``; unmasked choices run.

    ## Observation Space
    ``Box(0, high, (10 + 6 + 5 n + 3 m,), float32)``, the same for both agents (the paper's
    joint state, fully observed). Layout in ``drone_charger_marl.observation``; most
    features lie in [0, 1]. ``state()`` returns the same vector. ``observation="relative"``
    appends ``3 + 3 m`` physical quantities seen from the drone (flight times and energy left
    to the next target and to each charging point, the charger's travel times, stages left).

    ## Rewards
    Shared by both agents. ``reward="paper"`` (default): the paper's four cases
    (observation, charging, failure -20 x (n - sum nu), completion 40 x u/t); see
    ``drone_charger_marl.reward``. ``reward="sparse"``: u(E)/t(E) at a successful end,
    else 0. ``reward="rate"``: utility gained minus rho x time taken, each stage (utility
    units), a failed episode -1 in all; rho is ``set_rate(rho)`` (0 at first).
    Rewards train; the leaderboard scores the objective in ``info["metrics"]``.

    ## Starting State
    Both vehicles at the depot (charging point 0), battery full, clocks 0. With
    ``scenario=``/``deployments=``, each reset draws a deployment with the env's seeded RNG
    (``options={"deployment": d_or_id}`` picks one instead).

    ## Episode End
    Terminated on success (home after the last PoI), on depletion (a move needs more
    energy than left) or when the drone is stranded (paper's Case C). Truncated after
    3 (n + 1) stages. At the end ``info[agent]["metrics"]`` holds objective, utility,
    total_time, flight/observing/charging/waiting time, charging_stops, success.
    ``info[agent]["action_mask"]`` (int8) is given at every step: drone [charge allowed,
    observe allowed], charger the charging points the drone can reach now.

    ## Arguments
    ``deployment`` (a Deployment or a standard id), or ``scenario`` + ``split``, or
    ``deployments`` (one of the three); ``reward`` ("paper" | "sparse" | "rate"),
    ``reward_config`` (a ``RewardConfig``, overrides ``reward``), ``observation`` ("spec" |
    "relative"), ``render_mode``.

    ## Version History
    * v1: first version (SPEC v1).
    """

    metadata = {
        "name": "drone_charger_v1",
        "render_modes": list(RENDER_MODES),
        "render_fps": 2,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        deployment: Deployment | str | None = None,
        scenario: str | None = None,
        split: str = "train",
        deployments: Sequence[Deployment] | None = None,
        reward: str = "paper",
        reward_config: RewardConfig | None = None,
        render_mode: str | None = None,
        observation: str = "spec",
    ) -> None:
        self.observation = check_observation(observation)
        """The observation option: ``"spec"`` (SPEC's vector) or ``"relative"`` (appended block)."""
        self.reward_config = resolve_reward(reward, reward_config)
        self._rate = self.reward_config.rate
        self.deployments = resolve_deployments(deployment, scenario, split, deployments)
        for k, d in enumerate(self.deployments):
            check_feasible(d, "deployment" if deployment is not None else f"deployments[{k}]")
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ConfigError(f"render_mode ({_short(render_mode)}) must be None or one of {RENDER_MODES}.")
        self.render_mode = render_mode
        first = self.deployments[0]
        self.n, self.m = first.n, first.m
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self._obs_space = observation_space(self.n, self.m, self.observation)
        self._action_spaces = {
            DRONE: drone_action_space(first.params),
            CHARGER: charger_action_space(self.m, first.params),
        }
        self.state_space = self._obs_space
        self.np_random, _ = seeding.np_random(None)
        self._sims: dict[str, tuple[Simulator, ObservationEncoder]] = {}
        self.sim: Simulator | None = None
        self._encoder: ObservationEncoder | None = None
        self._renderer: Any = None

    # PettingZoo asks these to return the same object each call: they are built once.
    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Tuple:
        self._check_agent(agent)
        return self._action_spaces[agent]

    def _check_agent(self, agent: str) -> None:
        if agent not in AGENTS:
            raise ConfigError(f"agent ({_short(agent)}) must be one of {list(AGENTS)}.")

    @property
    def rate(self) -> float:
        """rho of the rate reward (utility per time unit)."""
        return self._rate

    def set_rate(self, rate: float) -> None:
        """Set rho of ``reward="rate"`` (a finite number >= 0), from the next stage on: a learner's
        Dinkelbach update, e.g. the mean objective of its recent episodes."""
        if self.reward_config.kind != "rate":
            raise ConfigError(
                f"set_rate needs reward='rate'; this env's reward is {self.reward_config.kind!r}."
            )
        self._rate = check_rate(rate)
        for sim, _ in self._sims.values():
            sim.set_rate(self._rate)

    @property
    def deployment(self) -> Deployment:
        if self.sim is None:
            raise RuntimeError("call reset() first.")
        return self.sim.deployment

    def _select(self, options: dict[str, Any] | None) -> Deployment:
        if options is not None and not isinstance(options, dict):
            raise ConfigError(f"options ({_short(options)}) must be a dict or None.")
        chosen = (options or {}).get("deployment")
        if chosen is None:
            if len(self.deployments) == 1:
                return self.deployments[0]
            return self.deployments[int(self.np_random.integers(len(self.deployments)))]
        d = chosen
        if isinstance(chosen, str):
            from drone_charger_marl.standard_set import get_deployment

            d = get_deployment(chosen)
        if not isinstance(d, Deployment) or (d.n, d.m) != (self.n, self.m):
            raise ConfigError(
                f"options['deployment'] ({_short(chosen)}) must be a Deployment (or standard id) with "
                f"n={self.n}, m={self.m}."
            )
        check_feasible(d, "options['deployment']")
        return d

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        if seed is not None:
            self.np_random, _ = seeding.np_random(check_seed(seed))
        d = self._select(options)
        cached = self._sims.get(d.id)
        if cached is None or cached[0].deployment is not d:
            sim = Simulator(d, self.reward_config)
            sim.set_rate(self._rate)
            cached = (sim, ObservationEncoder(sim, self.observation))
            self._sims[d.id] = cached
        self.sim, self._encoder = cached
        self.sim.reset()
        obs = self._encoder.reset()
        self.agents = list(AGENTS)
        if self._renderer is not None:
            self._renderer.reset()
        infos = self._infos(None)
        if self.render_mode == "human":
            self.render()
        return {DRONE: obs.copy(), CHARGER: obs.copy()}, infos

    def _infos(self, result: StageResult | None, disc: tuple[int, int] = (0, 0)) -> dict[str, dict[str, Any]]:
        sim = self.sim
        d_info: dict[str, Any] = {"action_mask": sim.drone_mask()}
        c_info: dict[str, Any] = {"action_mask": sim.reachable_cps().astype(np.int8)}
        if result is not None:
            d_info["applied_action"] = (disc[0], result.tau)
            c_info["applied_action"] = (disc[1], result.charge_time)
            d_info["case"] = c_info["case"] = result.case
            if result.terminated or result.truncated:
                metrics = sim.metrics()
                metrics["failure"] = sim.failure
                metrics["deployment_id"] = sim.deployment.id
                d_info["metrics"] = metrics
                c_info["metrics"] = dict(metrics)
        return {DRONE: d_info, CHARGER: c_info}

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[
        dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict[str, Any]]
    ]:
        if not self.agents:
            raise RuntimeError("step() called with no live agents; call reset() first.")
        if not isinstance(actions, dict):
            raise InvalidActionError(f"actions ({_short(actions)}) must be a dict {{agent: action}}.")
        if len(actions) != 2 or DRONE not in actions or CHARGER not in actions:
            missing = [a for a in AGENTS if a not in actions]
            if missing:
                raise InvalidActionError(
                    f"actions must hold both agents {list(AGENTS)}; missing {missing[0]!r}."
                )
            extra = next(k for k in actions if k not in AGENTS)
            raise InvalidActionError(
                f"actions key {_short(extra)} is not an agent; actions must hold exactly {list(AGENTS)}."
            )
        drone_action = actions[DRONE]
        charger_action = actions[CHARGER]
        a, tau = parse_hybrid(drone_action, 2, DRONE)
        ck, tau_c = parse_hybrid(charger_action, self.m, CHARGER)
        result = self.sim.step(a, tau, ck, tau_c)
        obs = self._encoder.update()
        r = float(result.reward)
        term, trunc = result.terminated, result.truncated
        infos = self._infos(result, (a, ck))
        if term or trunc:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return (
            {DRONE: obs.copy(), CHARGER: obs.copy()},
            {DRONE: r, CHARGER: r},
            {DRONE: term, CHARGER: term},
            {DRONE: trunc, CHARGER: trunc},
            infos,
        )

    def state(self) -> np.ndarray:
        if self._encoder is None:
            raise RuntimeError("call reset() first.")
        return self._encoder.vec.copy()

    def render(self) -> Any:
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() called without render_mode; pass render_mode=...")
            return None
        if self.sim is None:
            raise RuntimeError("call reset() before render().")
        from drone_charger_marl import render as render_mod

        if self.render_mode == "ansi":
            return render_mod.render_ansi(self.sim)
        if self._renderer is None:
            self._renderer = render_mod.MapRenderer(human=self.render_mode == "human")
        return self._renderer.draw(self.sim)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
