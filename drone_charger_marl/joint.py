"""The paper's joint single-agent view (SPEC 7) and its two SB3-ready adapters.

``JointEnv``: ``Tuple(Discrete(2m), Box(0, 10, (1,)))`` with a_dis = m * a + c_k; a_con is
tau when a = 1 and tau~ when a = 0. Its ``action_masks()`` (and ``info["action_mask"]``)
is over the 2m joint discrete actions: a charge action (a = 0, c_k) is allowed when the
drone can reach c_k; an observe action (a = 1, any c_k) when observing is allowed.

``DiscreteJointActions``: ``Discrete(2m * 3)``, index = 3 a_dis + t with times {4, 6, 8}
(the paper's DQN adaptation). ``BoxJointActions``: ``Box(-1, 1, (2,))``, the first output
evenly discretised into the 2m joint actions, the second mapped affinely onto the time
range of the chosen action: [4, 8] for observation, [0, 10] for charging (the paper's
TD3 adaptation).

Masks (one convention for every id, adapter and vector env): ``info["action_mask"]`` and
``action_masks()`` are the same 0/1 ``int8`` array over the discrete action space of the env
they come from (Gymnasium's ``Discrete.sample(mask=...)`` type; sb3-contrib's MaskablePPO takes
it as is). ``JointEnv``: 2m entries; ``DiscreteJointActions``: 2m * len(times) (the joint mask
repeated over the times). ``BoxJointActions`` has no mask over its Box (no ``action_mask`` key,
no ``action_masks()``: MaskablePPO does not apply); both adapters report the 2m joint mask as
``info["joint_action_mask"]``. ``env.unwrapped`` is always the ``JointEnv``, so
``env.unwrapped.action_masks()`` is the 2m joint mask; an adapter's own is
``env.get_wrapper_attr("action_masks")()`` (what SB3's ``DummyVecEnv.env_method`` calls).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from drone_charger_marl import constants as C
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.env import CHARGER, DRONE, DroneChargerParallelEnv, check_seed
from drone_charger_marl.errors import ConfigError, InvalidActionError, InvalidActionTypeError
from drone_charger_marl.reward import RewardConfig
from drone_charger_marl.spaces import _short, as_array, hybrid_space, parse_hybrid


def split_joint(a_dis: int, m: int) -> tuple[int, int]:
    """a_dis = m * a + c_k -> (a, c_k)."""
    return divmod(a_dis, m)


def stage_as_joint(a: int, tau: float, ck: int, tau_c: float, m: int) -> tuple[int, float]:
    """A stage's actions (a, tau, c_k, tau~) as the joint action (m * a + c_k, a_con): a_con is the
    drone's observing time when it observes, else the charging time (what ``JointEnv`` executes)."""
    return m * a + ck, (tau if a == 1 else tau_c)


def joint_mask(infos: dict[str, dict[str, Any]], m: int) -> np.ndarray:
    """Mask over the 2m joint discrete actions from the two agents' masks."""
    drone, charger = infos[DRONE]["action_mask"], infos[CHARGER]["action_mask"]
    mask = np.empty(2 * m, dtype=np.int8)
    mask[:m] = charger if drone[0] else 0
    mask[m:] = drone[1]
    return mask


class JointEnv(gym.Env):
    """One agent choosing the joint hybrid action of drone and charger (SPEC 7).

    Observations, rewards, termination, truncation and metrics are those of
    ``DroneChargerParallelEnv`` (shared reward, same state vector); ``info`` carries
    ``action_mask`` (int8) over 2m, ``metrics`` at the end, and ``applied_action`` per agent.
    Arguments as for the ParallelEnv (``deployment`` | ``scenario`` + ``split`` |
    ``deployments``; ``reward``; ``reward_config``; ``observation``; ``render_mode``), also as
    ``gymnasium.make`` kwargs. ``set_rate(rho)`` sets rho of ``reward="rate"`` (through wrappers:
    ``env.unwrapped.set_rate`` or ``env.get_wrapper_attr("set_rate")``).
    """

    metadata = {"render_modes": ["human", "rgb_array", "ansi"], "render_fps": 2}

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
        self.parallel = DroneChargerParallelEnv(
            deployment=deployment,
            scenario=scenario,
            split=split,
            deployments=deployments,
            reward=reward,
            reward_config=reward_config,
            render_mode=render_mode,
            observation=observation,
        )
        self.observation = self.parallel.observation
        self.render_mode = render_mode
        self.m = self.parallel.m
        self.n = self.parallel.n
        params = self.parallel.deployments[0].params
        self.time_high = max(max(params.tau_max_choices), params.max_charge_time)
        self.observation_space = self.parallel.observation_space(DRONE)
        self.action_space = hybrid_space(2 * self.m, 0.0, self.time_high)
        self._mask = np.ones(2 * self.m, dtype=np.int8)

    @property
    def sim(self) -> Any:
        return self.parallel.sim

    @property
    def rate(self) -> float:
        """rho of the rate reward (utility per time unit)."""
        return self.parallel.rate

    def set_rate(self, rate: float) -> None:
        """Set rho of ``reward="rate"`` (``DroneChargerParallelEnv.set_rate``)."""
        self.parallel.set_rate(rate)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        seed = None if seed is None else check_seed(seed)  # before Gymnasium's, which refuses np.int64
        super().reset(seed=seed)
        obs, infos = self.parallel.reset(seed=seed, options=options)
        return obs[DRONE], self._info(infos)

    def _info(self, infos: dict[str, dict[str, Any]]) -> dict[str, Any]:
        self._mask = joint_mask(infos, self.m)
        info: dict[str, Any] = {"action_mask": self._mask.copy()}
        d_info, c_info = infos[DRONE], infos[CHARGER]
        if "applied_action" in d_info:
            info["applied_action"] = {DRONE: d_info["applied_action"], CHARGER: c_info["applied_action"]}
            info["case"] = d_info["case"]
        if "metrics" in d_info:
            info["metrics"] = d_info["metrics"]
        return info

    def to_parallel_actions(self, action: Any) -> dict[str, Any]:
        a_dis, a_con = parse_hybrid(action, 2 * self.m, "joint")
        a, ck = split_joint(a_dis, self.m)
        if a == 1:
            return {DRONE: (1, a_con), CHARGER: (ck, 0.0)}
        return {DRONE: (0, 0.0), CHARGER: (ck, a_con)}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, rewards, terms, truncs, infos = self.parallel.step(self.to_parallel_actions(action))
        return obs[DRONE], rewards[DRONE], terms[DRONE], truncs[DRONE], self._info(infos)

    def action_masks(self) -> np.ndarray:
        """(2m,) int8 mask over the joint discrete actions: ``info["action_mask"]`` (MaskablePPO)."""
        return self._mask.copy()

    def render(self) -> Any:
        return self.parallel.render()

    def close(self) -> None:
        self.parallel.close()


def discrete_to_hybrid(actions: Any, m: int, times: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """``DiscreteJointActions``' map for a batch: indices (B,) -> (a_dis (B,) int64, time (B, 1) float32).

    index = len(times) * a_dis + t; every index must be an integer in [0, 2m * len(times)).
    """
    n = 2 * m * len(times)
    arr = as_array(actions, "actions")
    if arr.ndim != 1:
        raise InvalidActionError(f"actions must be a (B,) array of indices, got shape {arr.shape}.")
    if not np.issubdtype(arr.dtype, np.integer) or arr.dtype == np.bool_:
        raise InvalidActionError(f"actions (dtype {arr.dtype}) must be integers in [0, {n}).")
    bad = (arr < 0) | (arr >= n)
    if bad.any():
        e = int(np.flatnonzero(bad)[0])
        raise InvalidActionError(f"action of env {e} ({int(arr[e])}) must be in [0, {n}).")
    a_dis, t = np.divmod(arr.astype(np.int64), len(times))
    return a_dis, np.asarray(times, dtype=np.float32)[t][:, None]


def discrete_mask(mask: np.ndarray, num_times: int) -> np.ndarray:
    """The joint mask (..., 2m) repeated over the times: the mask of ``Discrete(2m * num_times)``."""
    return np.repeat(mask, num_times, axis=-1)


def check_times(times: Any, field: str = "times") -> tuple[float, ...]:
    """The discrete adapters' time choices as floats: a non-empty sequence of finite numbers >= 0
    (not bools, not a string), else a ``ConfigError`` naming ``field``."""
    if isinstance(times, (str, bytes, dict)) or not isinstance(times, (Sequence, np.ndarray)):
        raise ConfigError(f"{field} ({_short(times)}) must be a non-empty sequence of times, e.g. (4, 6, 8).")
    out = []
    for k, t in enumerate(times):
        if isinstance(t, (bool, np.bool_)) or not isinstance(t, (int, float, np.integer, np.floating)):
            raise ConfigError(f"{field}[{k}] ({_short(t)}) must be a number (not a bool).")
        try:
            value = float(t)
        except OverflowError:
            value = math.inf
        if not (math.isfinite(value) and value >= 0.0):
            raise ConfigError(f"{field}[{k}] ({_short(t)}) must be a finite time >= 0.")
        out.append(value)
    if not out:
        raise ConfigError(f"{field} must be non-empty.")
    return tuple(out)


def as_float_array(actions: Any, what: str = "actions") -> np.ndarray:
    """``actions`` as a float64 array: real numbers only (an int beyond the float range is not finite;
    bools, complex numbers, strings and other objects are ``InvalidActionTypeError``)."""
    arr = as_array(actions, what)
    if arr.dtype.kind in "fiu":
        return arr.astype(np.float64, copy=False)
    if arr.dtype.kind == "O" and not any(
        isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating))
        for v in arr.reshape(-1).tolist()
    ):
        try:
            return arr.astype(np.float64)
        except OverflowError:
            raise InvalidActionError(
                f"{what} ({_short(actions)}) must be finite (beyond the float range)."
            ) from None
    raise InvalidActionTypeError(f"{what} ({_short(actions)}, dtype {arr.dtype}) must be real numbers.")


def box_ranges(params: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    """(observation time range, charging time range) of ``BoxJointActions`` for ``params``."""
    return (params.tau_min, max(params.tau_max_choices)), (0.0, params.max_charge_time)


def box_to_hybrid(
    actions: Any, m: int, obs_range: tuple[float, float], charge_range: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """``BoxJointActions``' map for a batch: (B, 2) in [-1, 1] -> (a_dis (B,) int64, time (B, 1) float32).

    u[0] (clipped) is evenly discretised into the 2m joint actions; u[1] (clipped) maps affinely
    onto ``obs_range`` when the chosen action observes (a_dis >= m), ``charge_range`` otherwise.
    """
    arr = as_float_array(actions)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InvalidActionError(f"actions must have shape (B, 2), got {arr.shape}.")
    finite = np.isfinite(arr).all(axis=1)
    if not finite.all():
        e = int(np.flatnonzero(~finite)[0])
        raise InvalidActionError(f"action of env {e} ({arr[e].tolist()}) must be finite.")
    u = np.clip(arr, -1.0, 1.0)
    k = 2 * m
    a_dis = np.minimum(((u[:, 0] + 1.0) / 2.0 * k).astype(np.int64), k - 1)
    observing = a_dis >= m
    lo = np.where(observing, obs_range[0], charge_range[0])
    hi = np.where(observing, obs_range[1], charge_range[1])
    return a_dis, (lo + (u[:, 1] + 1.0) / 2.0 * (hi - lo)).astype(np.float32)[:, None]


class DiscreteJointActions(gym.ActionWrapper):
    """``Discrete(2m * len(times))``: joint discrete action x time from ``times``."""

    def __init__(self, env: gym.Env, times: Sequence[float] = C.DQN_TIMES) -> None:
        super().__init__(env)
        self.times = check_times(times)
        self.m = env.unwrapped.m
        self.action_space = spaces.Discrete(2 * self.m * len(self.times))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, self._info(info)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(self.action(action))
        return obs, reward, terminated, truncated, self._info(info)

    def _info(self, info: dict[str, Any]) -> dict[str, Any]:
        """``action_mask`` over this space (2m * len(times)); the 2m one as ``joint_action_mask``."""
        info = dict(info)
        joint = info["joint_action_mask"] = info.pop("action_mask")
        info["action_mask"] = discrete_mask(joint, len(self.times))
        return info

    def action(self, action: Any) -> tuple[int, np.ndarray]:
        if isinstance(action, np.ndarray) and action.shape in ((), (1,)):
            action = action.reshape(()).item()
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
            raise InvalidActionError(
                f"action ({_short(action)}) must be an integer in [0, {self.action_space.n})."
            )
        if not 0 <= int(action) < self.action_space.n:
            raise InvalidActionError(f"action ({_short(action)}) must be in [0, {self.action_space.n}).")
        a_dis, t = discrete_to_hybrid(np.array([int(action)]), self.m, self.times)
        return int(a_dis[0]), t[0]

    def action_masks(self) -> np.ndarray:
        """(2m * len(times),) int8 mask over this ``Discrete``: ``info["action_mask"]`` (MaskablePPO)."""
        return discrete_mask(self.env.unwrapped.action_masks(), len(self.times))


class BoxJointActions(gym.ActionWrapper):
    """``Box(-1, 1, (2,))``: evenly discretised joint action, affinely mapped time.

    A Box has no mask: ``info`` carries no ``action_mask`` and there is no ``action_masks()``
    (MaskablePPO does not apply). The 2m joint mask, over the joint actions that u[0] is
    discretised into, is ``info["joint_action_mask"]`` (int8).
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        base = env.unwrapped
        self.m = base.m
        self.obs_range, self.charge_range = box_ranges(base.parallel.deployments[0].params)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, _box_info(info)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(self.action(action))
        return obs, reward, terminated, truncated, _box_info(info)

    def get_wrapper_attr(self, name: str) -> Any:
        """As ``gym.Wrapper``'s, but ``action_masks`` is not looked up in the joint env below: its 2m
        mask is not over this Box (``info["joint_action_mask"]`` is)."""
        if name == "action_masks":
            raise AttributeError(
                "BoxJointActions has no action_masks(): a Box action has no mask, so MaskablePPO does "
                "not apply; the 2m joint mask is info['joint_action_mask']."
            )
        return super().get_wrapper_attr(name)

    def has_wrapper_attr(self, name: str) -> bool:
        return name != "action_masks" and super().has_wrapper_attr(name)

    def action(self, action: Any) -> tuple[int, np.ndarray]:
        arr = as_float_array(action, "action")
        if arr.shape != (2,):
            raise InvalidActionError(f"action ({_short(action)}) must have shape (2,), got {arr.shape}.")
        if not np.isfinite(arr).all():
            raise InvalidActionError(f"action ({_short(action)}) must be finite.")
        a_dis, t = box_to_hybrid(arr[None], self.m, self.obs_range, self.charge_range)
        return int(a_dis[0]), t[0]


def _box_info(info: dict[str, Any]) -> dict[str, Any]:
    """The joint env's info with its 2m mask as ``joint_action_mask`` (a Box has no ``action_mask``)."""
    info = dict(info)
    info["joint_action_mask"] = info.pop("action_mask")
    return info


def make_joint_discrete(**kwargs: Any) -> DiscreteJointActions:
    """Entry point of ``drone_charger_marl/JointDiscrete-v1`` (kwarg ``times`` optional)."""
    times = kwargs.pop("times", C.DQN_TIMES)
    return DiscreteJointActions(JointEnv(**kwargs), times=times)


def make_joint_box(**kwargs: Any) -> BoxJointActions:
    """Entry point of ``drone_charger_marl/JointBox-v1``."""
    return BoxJointActions(JointEnv(**kwargs))
