"""``JointVectorEnv`` as a Stable-Baselines3 ``VecEnv``, with the paper's joint-action adapters.

SB3 does not take a Gymnasium ``VectorEnv``; its ``VecEnv`` API differs in three ways, which
``SB3JointVecEnv`` bridges:

* **SAME_STEP autoreset.** When env ``i`` ends an episode, ``step_wait`` resets it at once
  (``reset(options={"reset_mask": done})`` on the native env: the next deployment of env
  ``i``'s own draw stream, as the NEXT_STEP autoreset would have drawn it), returns the new
  episode's first observation in row ``i`` and puts the final one in
  ``infos[i]["terminal_observation"]``, with ``infos[i]["TimeLimit.truncated"]`` (truncated
  and not terminated) and ``infos[i]["metrics"]`` (the single env's end-of-episode metrics).
* **A list of B info dicts** (empty for envs that did not end an episode this step).
* **SB3 action spaces**: ``actions="discrete"`` is ``DiscreteJointActions``'
  ``Discrete(2m * len(times))`` (DQN, MaskablePPO), ``actions="box"`` is ``BoxJointActions``'
  ``Box(-1, 1, (2,))`` (TD3); the batched maps are ``joint.discrete_to_hybrid`` /
  ``joint.box_to_hybrid``, which those wrappers use too.

``env_method("action_masks")`` (what sb3-contrib's ``MaskablePPO`` calls) returns the B
int8 masks over the SB3 action space (``discrete`` only; the masks' one dtype, as every env's). With ``seed(s)`` before ``reset()``,
env ``i`` follows exactly the trajectory of sub-env ``i`` of ``DummyVecEnv`` over
``DiscreteJointActions(JointEnv(...))`` (or ``BoxJointActions``) seeded ``s`` (SB3 seeds
sub-env ``i`` with ``s + i``); ``tests/test_vector_learners.py`` checks it step by step.

Differences from that ``DummyVecEnv``: per-step infos carry only the end-of-episode keys
above (no ``action_mask`` / ``applied_action`` / ``case``; use ``action_masks()``), and
``reset_infos`` are empty dicts.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from drone_charger_marl import constants as C
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import box_ranges, box_to_hybrid, check_times, discrete_mask, discrete_to_hybrid
from drone_charger_marl.spaces import as_array
from drone_charger_marl.vector import JointVectorEnv

ACTION_KINDS = ("discrete", "box")
_ENV_METHODS = ("action_masks",)


class SB3JointVecEnv(VecEnv):
    """B joint envs (SPEC 7) stepped by ``JointVectorEnv``, behind SB3's ``VecEnv`` API.

    ``num_envs``; ``actions`` (``"discrete"`` | ``"box"``); ``times`` (the discrete adapter's
    times, default the paper's {4, 6, 8}); other keyword arguments go to ``JointVectorEnv``
    (``deployment`` | ``scenario`` + ``split`` | ``deployments``, ``reward``, ``reward_config``).
    """

    def __init__(
        self,
        num_envs: int,
        actions: str = "discrete",
        times: Sequence[float] = C.DQN_TIMES,
        **env_kwargs: Any,
    ) -> None:
        if actions not in ACTION_KINDS:
            raise ConfigError(f"actions ({actions!r}) must be one of {list(ACTION_KINDS)}.")
        self.venv = JointVectorEnv(num_envs=num_envs, **env_kwargs)
        self.kind = actions
        self.m = self.venv.m
        self.render_mode = None
        if actions == "discrete":
            self.times = check_times(times)
            action_space: spaces.Space = spaces.Discrete(2 * self.m * len(self.times))
        else:
            self.times = ()
            self.obs_range, self.charge_range = box_ranges(self.venv.deployments[0].params)
            action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        super().__init__(self.venv.num_envs, self.venv.single_observation_space, action_space)
        self._actions: np.ndarray | None = None

    # ---------------------------------------------------------------------------- VecEnv API
    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        distinct = {repr(sorted(o.items())) for o in self._options}
        if len(distinct) > 1:
            raise ConfigError(
                f"reset options ({self._options!r}) must be the same for every env of SB3JointVecEnv."
            )
        obs, _ = self.venv.reset(seed=seeds, options=dict(self._options[0]) or None)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def _hybrid(self, actions: Any) -> tuple[np.ndarray, np.ndarray]:
        if self.kind == "discrete":
            arr = as_array(actions, "actions")
            return discrete_to_hybrid(arr.reshape(-1) if arr.ndim == 2 else arr, self.m, self.times)
        return box_to_hybrid(actions, self.m, self.obs_range, self.charge_range)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async(actions).")
        actions, self._actions = self._actions, None
        obs, reward, term, trunc, info = self.venv.step(self._hybrid(actions))
        done = term | trunc
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done.any():
            metrics = info["metrics"]
            for i in np.flatnonzero(done).tolist():
                infos[i] = {
                    "terminal_observation": obs[i],
                    "TimeLimit.truncated": bool(trunc[i] and not term[i]),
                    "metrics": {k: _item(v[i]) for k, v in metrics.items() if not k.startswith("_")},
                }
            obs, _ = self.venv.reset(options={"reset_mask": done})
        return obs, reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.venv.close()

    def action_masks(self) -> np.ndarray:
        """(B, n) int8 masks over the SB3 action space (``actions="discrete"`` only)."""
        if self.kind != "discrete":
            raise ConfigError("action_masks() needs actions='discrete' (the Box adapter has no mask).")
        return discrete_mask(self.venv.action_masks(), len(self.times))

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """``render_mode``, ``action_masks`` and the native env's attributes, once per env."""
        if attr_name == "action_masks" and self.kind != "discrete":
            raise AttributeError("action_masks (the Box adapter has no mask)")
        source = self if attr_name in ("render_mode", "action_masks", "times") else self.venv
        value = getattr(source, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise ConfigError(f"set_attr ({attr_name!r}): SB3JointVecEnv's sub-envs have no settable attributes.")

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        """Only ``action_masks``: one mask row per env in ``indices``."""
        if method_name not in _ENV_METHODS:
            raise AttributeError(f"env_method ({method_name!r}) must be one of {list(_ENV_METHODS)}.")
        masks = self.action_masks()
        return [masks[i] for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def _item(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value
