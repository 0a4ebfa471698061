"""DQN and TD3: off-the-shelf learners on the paper's joint-view adapters.

Stable-Baselines3 (and sb3-contrib) do all of the learning; this module only picks the space
adapter, the hyperparameters, and wires SB3 to the package's logging, checkpoints and
evaluation.

- ``DQN``: SB3 DQN on ``DiscreteJointActions`` (Discrete(2m x 3): joint action x time in
  {4, 6, 8}), the paper's DQN adaptation. No action masks (the paper uses none; SB3's DQN
  has no masking).
- ``TD3``: SB3 TD3 on ``BoxJointActions`` (Box(-1, 1, (2,)): the first output evenly
  discretised into the 2m joint actions, the second the time), the paper's TD3 adaptation.

PPO-Mask and HPPO, formerly sb3-contrib's MaskablePPO and a separate package, are configurations
of the PPO core ``baselines.ppo`` (docs/baselines.md).

A run writes to ``out_dir``: ``metrics.csv`` and ``tb/`` (``RunLogger``; SB3's own scalars
are forwarded as ``losses/*`` and ``charts/sb3_*``), ``checkpoint.pt`` for resume,
``policy.pt`` (the best policy on the held-out train deployments; what ``train`` returns and
the competitor loads) and ``final.pt``. Every file is a weights-only checkpoint
(``baselines.common.checkpoint``: written atomically, read with ``torch.load(...,
weights_only=True)``); nothing is pickled, and SB3 ``.zip`` files (cloudpickle) are refused.

- Policy files (kind ``sb3-policy``) hold the acting part of the SB3 policy's ``state_dict``
  (``ACTING_PREFIXES``: DQN's Q-network, TD3's actor), the config and the scenario. Loading builds the policy afresh from this module's
  code (``build_policy``: the algorithm's ``MlpPolicy`` with the config's ``net_arch`` on the
  scenario adapter's spaces) and loads those weights. ``python -m baselines.sb3_agents convert``
  turns an SB3 ``.zip`` into one, reading only its weights (``convert_sb3_zip``).
- ``checkpoint.pt`` (kind ``sb3-run``) is the whole run as tensors and plain values: every
  state_dict SB3 itself saves (policy with target networks, optimisers), the replay buffer's
  filled rows (DQN, TD3), SB3's counters, last observation and episode-info buffers, the
  global torch / numpy / Python RNG states and the action space's generator, the env's
  deployment RNG and the episode in progress (its deployment and actions, replayed into the
  fresh env: the env is deterministic given both), and this run's own counters. With
  ``num_envs`` N > 1 SB3 steps an ``SB3JointVecEnv`` of N envs (SB3's own ``n_envs``,
  ``train_freq`` and ``gradient_steps``; docs/baselines.md), and the checkpoint holds that vector
  env's whole state (``JointVectorEnv.state_dict``) and the N episodes' running sums instead.

Checkpoints are taken at the start of the first SB3 collection (an off-policy ``train_freq``
block) after every ``checkpoint_every`` steps, where the previous collection
and its training are complete, so that a resumed run continues an uninterrupted one exactly.

Seeding: SB3's ``seed=`` seeds Python's, numpy's and torch's *global* generators (SB3's
design); with one torch thread a run is reproducible on CPU, and a resumed run repeats the
uninterrupted one bit for bit (on CPU; tests/test_checkpoint_safety.py) except for wall
times.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import pathlib
import pickle
import random
import sys
import zipfile
from collections import deque
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import KVWriter, Logger
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.save_util import recursive_getattr

from baselines.common import validate
from baselines.common.budget import config_for_budget
from baselines.common.checkpoint import load_checkpoint, one_line, remove_stale_temporaries, save_checkpoint
from baselines.common.evaluation import JointAct, evaluate_objective
from baselines.common.joint_policy import JointViewPolicy
from baselines.common.logger import RunLogger
from baselines.common.loop import arrays_of, tensors_of
from baselines.common.seeding import numpy_state, set_numpy_state
from baselines.common.splits import train_eval_split
from drone_charger_marl import constants as C
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.errors import CheckpointError, ConfigError, UnknownNameError
from drone_charger_marl.joint import BoxJointActions, DiscreteJointActions, JointEnv
from drone_charger_marl.sb3_vec import SB3JointVecEnv
from drone_charger_marl.standard_set import check_scenario, load_deployments

RUN_STATE_KIND = "sb3-run"
POLICY_KIND = "sb3-policy"


@dataclasses.dataclass(frozen=True)
class SB3Config:
    """Settings every SB3 baseline shares. Frozen; validated on construction."""

    algo: ClassVar[str] = ""
    total_steps: int = 200_000
    """Environment steps (stages) of training."""
    eval_every: int = 5_000
    """Evaluate the deterministic policy on the held-out train deployments every this many steps."""
    eval_deployments: int = 20
    """The last this many train deployments are held out for evaluation (one episode each)."""
    checkpoint_every: int = 5_000
    """Checkpoint (model, replay buffer, counters) at the first episode end after every this many steps."""
    reward: str = "paper"
    """Training reward of the env (``paper``: SPEC 5's four cases; ``sparse``)."""
    hidden: tuple[int, ...] = (256, 256)
    """Hidden widths of the policy and value networks (SB3 ``net_arch``)."""
    gamma: float = 0.995
    """Discount factor (the paper's lambda, as for HaDMC)."""
    learning_rate: float = 1e-4
    """Adam learning rate."""
    device: str = "cpu"
    """torch device for SB3 (``cpu``, ``cuda``, ``auto``); these small MLPs run fastest on CPU."""
    num_envs: int = 1
    """SB3's ``n_envs``: 1 is one ``JointEnv`` adapter in SB3's ``DummyVecEnv`` (as before); N > 1
    an ``SB3JointVecEnv`` of N envs (``drone_charger_marl.sb3_vec``). ``total_steps`` must then be a
    multiple of N: SB3 steps all its envs at once, so the budget ends on a whole vector step."""
    gradient_steps: int = 1
    """SB3's ``gradient_steps``: gradient steps per round of ``train_freq`` steps of the vector env."""

    def __post_init__(self) -> None:
        names = ("total_steps", "eval_every", "eval_deployments", "checkpoint_every", "num_envs")
        validate.fields(self, (*names, "gradient_steps"), validate.positive_int)
        if self.total_steps % self.num_envs:
            raise ConfigError(
                f"total_steps ({self.total_steps}) must be a multiple of num_envs ({self.num_envs}): SB3 "
                "steps every env at once, so a run of N envs takes its env steps N at a time."
            )
        if self.reward not in ("paper", "sparse"):
            raise ConfigError(f"reward ({self.reward!r}) must be 'paper' or 'sparse'.")
        validate.widths("hidden", self.hidden)
        validate.fields(self, ("gamma", "learning_rate"), validate.unit_interval)
        validate.one_of("device", self.device, ("cpu", "cuda", "auto"))

    def algo_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of the SB3 constructor (besides policy, env, seed, device)."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class DQNConfig(SB3Config):
    """SB3 DQN on Discrete(2m x 3). SB3's defaults except where a field says otherwise."""

    algo: ClassVar[str] = "DQN"
    buffer_size: int = 100_000
    """Replay capacity (SB3: 1e6; 1e5 is the paper's R_pi size and holds a cpu-budget run's half)."""
    learning_starts: int = 1_000
    """Random steps before the first update."""
    batch_size: int = 256
    """Mini-batch size (the paper's b_mu)."""
    train_freq: int = 4
    """Steps of the (vector) env per round of ``gradient_steps`` updates (SB3 default; SB3's unit:
    with ``num_envs`` N a round comes every ``train_freq * N`` env steps)."""
    target_update_interval: int = 1_000
    """Env steps between hard target-network copies (SB3: 1e4, too slow for 2e5-step budgets)."""
    exploration_fraction: float = 0.3
    """Fraction of training over which epsilon decays linearly from 1 to ``exploration_final_eps``."""
    exploration_final_eps: float = 0.05
    """Final epsilon (SB3 default)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        names = ("buffer_size", "learning_starts", "batch_size", "train_freq", "target_update_interval")
        validate.fields(self, names, validate.positive_int)
        validate.unit_interval("exploration_fraction", self.exploration_fraction)
        validate.unit_interval("exploration_final_eps", self.exploration_final_eps, closed_low=True)

    def algo_kwargs(self) -> dict[str, Any]:
        return dict(
            learning_rate=self.learning_rate,
            buffer_size=self.buffer_size,
            learning_starts=self.learning_starts,
            batch_size=self.batch_size,
            gamma=self.gamma,
            train_freq=self.train_freq,
            gradient_steps=self.gradient_steps,
            target_update_interval=self.target_update_interval,
            exploration_fraction=self.exploration_fraction,
            exploration_final_eps=self.exploration_final_eps,
            policy_kwargs={"net_arch": list(self.hidden)},
        )


@dataclasses.dataclass(frozen=True)
class TD3Config(SB3Config):
    """SB3 TD3 on Box(-1, 1, (2,)). SB3's defaults except where a field says otherwise."""

    algo: ClassVar[str] = "TD3"
    learning_rate: float = 1e-3
    """Adam learning rate of actor and critics (SB3 default)."""
    buffer_size: int = 100_000
    """Replay capacity."""
    learning_starts: int = 1_000
    """Uniform-random steps before the first update."""
    batch_size: int = 256
    """Mini-batch size (SB3 default, the paper's b_mu)."""
    action_noise: float = 0.1
    """Std of the Gaussian exploration noise on both outputs (the paper's sigma)."""
    policy_delay: int = 2
    """Critic steps per actor step (SB3 default)."""
    target_policy_noise: float = 0.2
    """Target smoothing noise std (SB3 default)."""
    target_noise_clip: float = 0.5
    """Target smoothing noise clip (SB3 default)."""
    tau: float = 5e-3
    """Soft target update (SB3 default, the paper's delta)."""
    train_freq: int = 1
    """Steps of the (vector) env per round of ``gradient_steps`` updates (SB3 default: one update per
    env step with one env; SB3's unit: with ``num_envs`` N a round comes every ``train_freq * N`` env steps)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        validate.fields(
            self,
            ("buffer_size", "learning_starts", "batch_size", "policy_delay", "train_freq"),
            validate.positive_int,
        )
        validate.fields(
            self, ("action_noise", "target_policy_noise", "target_noise_clip"), validate.non_negative, True
        )
        validate.unit_interval("tau", self.tau)

    def algo_kwargs(self) -> dict[str, Any]:
        return dict(
            learning_rate=self.learning_rate,
            buffer_size=self.buffer_size,
            learning_starts=self.learning_starts,
            batch_size=self.batch_size,
            gamma=self.gamma,
            tau=self.tau,
            policy_delay=self.policy_delay,
            target_policy_noise=self.target_policy_noise,
            target_noise_clip=self.target_noise_clip,
            train_freq=self.train_freq,
            gradient_steps=self.gradient_steps,
            action_noise=NormalActionNoise(np.zeros(2), np.full(2, self.action_noise)),
            policy_kwargs={"net_arch": list(self.hidden)},
        )


CONFIGS: dict[str, type[SB3Config]] = {"DQN": DQNConfig, "TD3": TD3Config}
"""Competitor name -> config class."""

BUDGET_LENGTHS: dict[str, dict[str, int]] = {
    "smoke": {
        "eval_every": 500,
        "checkpoint_every": 200,
        "eval_deployments": 3,
        "learning_starts": 100,
        "batch_size": 32,
        "buffer_size": 5_000,
        "target_update_interval": 100,
    },
    "cpu": {},
    # 16 envs (SB3JointVecEnv), 2 gradient steps per vector step: 1/8 update per env step
    "1M": {
        "num_envs": 16,
        "train_freq": 1,
        "gradient_steps": 2,
        "eval_every": 20_000,
        "checkpoint_every": 20_000,
    },
    "paper": {"eval_every": 50_000, "checkpoint_every": 50_000},
}
"""Lengths per leaderboard budget (fields a config lacks are skipped; env steps come from the budget)."""


def sb3_config(name: str, **values: Any) -> SB3Config:
    """The config of SB3 baseline ``name`` with ``values`` set."""
    if name not in CONFIGS:
        raise UnknownNameError(f"SB3 baseline ({name!r}) is not one of {list(CONFIGS)}.")
    return CONFIGS[name](**values)


def budget_config(name: str, budget: str, env_steps: int, **overrides: Any) -> SB3Config:
    """The config of ``name`` for a named budget of ``env_steps`` steps, ``overrides`` on top."""
    if budget not in BUDGET_LENGTHS:
        raise ConfigError(f"budget ({budget!r}) has no SB3 lengths; known: {sorted(BUDGET_LENGTHS)}.")
    cls = CONFIGS.get(name)
    if cls is None:
        raise UnknownNameError(f"SB3 baseline ({name!r}) is not one of {list(CONFIGS)}.")
    fields = {f.name for f in dataclasses.fields(cls)}
    lengths = {k: v for k, v in BUDGET_LENGTHS[budget].items() if k in fields}
    return config_for_budget(cls, {"total_steps": ("env_steps", env_steps)}, lengths, overrides)


# ------------------------------------------------------------------------------ spaces and models
def _algo_class(name: str) -> type[BaseAlgorithm]:
    from stable_baselines3 import DQN, TD3

    return {"DQN": DQN, "TD3": TD3}[name]


def make_adapter(name: str, env: JointEnv) -> gym.ActionWrapper:
    """The paper's space adapter of baseline ``name`` around a joint view."""
    if name == "TD3":
        return BoxJointActions(env)
    return DiscreteJointActions(env, times=C.DQN_TIMES)


def make_train_env(name: str, cfg: SB3Config, deployments: list[Deployment]) -> gym.Env | SB3JointVecEnv:
    """The env SB3 trains ``name`` on: with ``cfg.num_envs`` 1 the paper's adapter around one
    ``JointEnv`` (in an ``_EpisodeTape``, for mid-episode checkpoints; SB3 wraps it in its
    ``DummyVecEnv``), else an ``SB3JointVecEnv`` of that many envs with the same adapter's space."""
    if cfg.num_envs == 1:
        return _EpisodeTape(make_adapter(name, JointEnv(deployments=deployments, reward=cfg.reward)))
    actions = "box" if name == "TD3" else "discrete"
    return SB3JointVecEnv(cfg.num_envs, actions=actions, deployments=list(deployments), reward=cfg.reward)


def build_model(name: str, cfg: SB3Config, env: gym.Env | SB3JointVecEnv, seed: int) -> BaseAlgorithm:
    """SB3's ``name`` with ``cfg``'s settings on ``env`` (``make_train_env``), seeded ``seed``."""
    return _algo_class(name)("MlpPolicy", env, seed=seed, device=cfg.device, verbose=0, **cfg.algo_kwargs())


def joint_act(name: str, model: BaseAlgorithm | BasePolicy, adapter: gym.ActionWrapper) -> JointAct:
    """The deterministic joint-view act function of a trained SB3 model (or of its policy)."""

    def act(obs: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
        raw, _ = model.predict(obs, deterministic=True)  # the paper's DQN and TD3 use no masks
        return adapter.action(raw)

    return act


# ------------------------------------------------------------------------------ policy files
ACTING_PREFIXES: dict[str, tuple[str, ...]] = {
    "DQN": ("q_net.",),
    "TD3": ("actor.",),
}
"""The keys of each SB3 policy's ``state_dict`` that ``policy.predict(..., deterministic=True)``
reads; policy files hold these only (no target networks, critics or value function)."""


def _check_name(name: str) -> None:
    if name not in CONFIGS:
        raise UnknownNameError(f"SB3 baseline ({name!r}) is not one of {list(CONFIGS)}.")


def _space_spec(space: gym.Space) -> dict[str, Any]:
    """A space as plain values (what a policy file records and a loader checks)."""
    if isinstance(space, gym.spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n)}
    if isinstance(space, gym.spaces.Box):
        return {
            "type": "Box",
            "shape": [int(x) for x in space.shape],
            "low": space.low.astype(float).tolist(),
            "high": space.high.astype(float).tolist(),
        }
    raise ConfigError(f"space ({space}) is neither Discrete nor Box.")


def _config_from_dict(name: str, values: dict[str, Any]) -> SB3Config:
    cls = CONFIGS[name]
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - fields)
    if unknown:
        raise ConfigError(f"config fields {unknown} are not fields of {cls.__name__}.")
    values = dict(values)
    if isinstance(values.get("hidden"), list):
        values["hidden"] = tuple(values["hidden"])
    return cls(**values)


def build_policy(
    name: str, cfg: SB3Config, observation_space: gym.Space, action_space: gym.Space
) -> BasePolicy:
    """A fresh SB3 policy of ``name`` as the algorithm builds it: its ``MlpPolicy`` with ``cfg``'s
    ``policy_kwargs`` (``net_arch``) on the given spaces, on CPU."""
    _check_name(name)
    kwargs = cfg.algo_kwargs()
    policy_class = _algo_class(name).policy_aliases["MlpPolicy"]
    lr = float(cfg.learning_rate)
    return policy_class(observation_space, action_space, lambda _: lr, **kwargs["policy_kwargs"])


def acting_state_dict(name: str, policy: BasePolicy) -> dict[str, torch.Tensor]:
    """The weights acting reads (``ACTING_PREFIXES``), detached CPU copies."""
    return {
        k: v.detach().cpu().clone()
        for k, v in policy.state_dict().items()
        if k.startswith(ACTING_PREFIXES[name])
    }


def save_policy(
    path: str | os.PathLike[str],
    name: str,
    scenario: str,
    cfg: SB3Config,
    policy: BasePolicy,
    info: dict[str, Any] | None = None,
) -> pathlib.Path:
    """Write the policy file (kind ``sb3-policy``) of an SB3 policy: acting weights + what rebuilds it."""
    _check_name(name)
    return save_checkpoint(
        path,
        POLICY_KIND,
        {
            "competitor": name,
            "scenario": scenario,
            "config": cfg.to_dict(),
            "observation_shape": [int(x) for x in policy.observation_space.shape],
            "action_space": _space_spec(policy.action_space),
            "policy": acting_state_dict(name, policy),
            "info": dict(info or {}),
        },
    )


def _policy_from_file(name: str, data: dict[str, Any], adapter: gym.Env, path: str) -> BasePolicy:
    """The policy of a loaded policy file, built afresh for ``adapter``'s spaces."""
    try:
        cfg = _config_from_dict(name, data["config"])
        obs_shape = tuple(int(x) for x in data["observation_shape"])
        action_spec = data["action_space"]
        weights = data["policy"]
        if not isinstance(weights, dict) or not all(isinstance(v, torch.Tensor) for v in weights.values()):
            raise TypeError("'policy' is not a dict of tensors")
    except (KeyError, TypeError, ValueError) as e:
        raise CheckpointError(f"policy checkpoint ({path!r}) is malformed: {one_line(e)}") from e
    if obs_shape != adapter.observation_space.shape or action_spec != _space_spec(adapter.action_space):
        raise CheckpointError(
            f"policy checkpoint ({path!r}) was trained on {data.get('scenario')} (observation {obs_shape}, "
            f"action {action_spec}); this scenario needs {adapter.observation_space.shape} / "
            f"{_space_spec(adapter.action_space)}."
        )
    policy = build_policy(name, cfg, adapter.observation_space, adapter.action_space)
    prefixes = ACTING_PREFIXES[name]
    expected = {k for k in policy.state_dict() if k.startswith(prefixes)}
    extra, missing = sorted(set(weights) - expected), sorted(expected - set(weights))
    if extra or missing:
        raise CheckpointError(
            f"policy checkpoint ({path!r}) does not hold {name}'s acting weights: missing {missing[:4]}, "
            f"unexpected {extra[:4]}."
        )
    try:
        policy.load_state_dict(weights, strict=False)
    except RuntimeError as e:
        raise CheckpointError(
            f"policy checkpoint ({path!r}) does not fit {name}'s policy: {one_line(e)}"
        ) from e
    policy.set_training_mode(False)
    return policy


def _config_from_sb3_data(name: str, data: dict[str, Any], where: str) -> SB3Config:
    """The config of an SB3 ``.zip``'s plain-JSON settings (its pickled ones are not read): every
    config field the zip records as a plain number or string, ``net_arch`` as ``hidden``,
    ``_total_timesteps`` as ``total_steps``; the defaults for the rest."""
    cls = CONFIGS[name]
    fields = {f.name for f in dataclasses.fields(cls)} - {"hidden", "total_steps", "device"}
    values: dict[str, Any] = {
        k: data[k]
        for k in fields
        if k in data and isinstance(data[k], (int, float, str)) and not isinstance(data[k], bool)
    }
    net_arch = (
        (data.get("policy_kwargs") or {}).get("net_arch")
        if isinstance(data.get("policy_kwargs"), dict)
        else None
    )
    if not (isinstance(net_arch, list) and net_arch and all(isinstance(w, int) for w in net_arch)):
        raise CheckpointError(f"{where}: policy_kwargs.net_arch ({net_arch!r}) is not a list of widths.")
    values["hidden"] = tuple(net_arch)
    if isinstance(data.get("_total_timesteps"), int) and data["_total_timesteps"] > 0:
        values["total_steps"] = data["_total_timesteps"]
    try:
        return cls(**values)
    except ConfigError as e:
        raise CheckpointError(f"{where}: its settings are not a {cls.__name__}: {e}") from e


def convert_sb3_zip(
    name: str, scenario: str, zip_path: str | os.PathLike[str], out_path: str | os.PathLike[str]
) -> pathlib.Path:
    """Turn an SB3 ``.zip`` (``model.save``) of ``name`` trained on ``scenario`` into a policy file.

    Only the zip's ``policy.pth`` (read with ``weights_only=True``) and the plain-JSON entries
    of its ``data`` member are read; the cloudpickled entries (``:serialized:``) are never
    decoded, so a malicious zip runs nothing. The whole state_dict must fit a fresh policy.
    """
    _check_name(name)
    scenario = check_scenario(scenario)
    where = f"SB3 zip ({str(zip_path)!r})"
    try:
        with zipfile.ZipFile(zip_path) as z:
            data = json.loads(z.read("data"))
            state = torch.load(io.BytesIO(z.read("policy.pth")), map_location="cpu", weights_only=True)
    except (
        KeyError,
        OSError,
        zipfile.BadZipFile,
        ValueError,
        pickle.UnpicklingError,
        RuntimeError,
        EOFError,
    ) as e:
        raise CheckpointError(f"{where} cannot be converted: {one_line(e)}") from e
    if not isinstance(data, dict) or not isinstance(state, dict):
        raise CheckpointError(f"{where} cannot be converted: 'data' or 'policy.pth' is not a dict.")
    cfg = _config_from_sb3_data(name, data, where)
    adapter = make_adapter(name, JointEnv(scenario=scenario, split="test"))
    policy = build_policy(name, cfg, adapter.observation_space, adapter.action_space)
    try:
        policy.load_state_dict(state)
    except RuntimeError as e:
        raise CheckpointError(f"{where} does not fit {name}'s policy on {scenario}: {one_line(e)}") from e
    steps = data.get("num_timesteps")
    info = {
        "num_timesteps": steps if isinstance(steps, int) else -1,
        "converted_from": pathlib.Path(zip_path).name,
    }
    return save_policy(out_path, name, scenario, cfg, policy, info)


# ------------------------------------------------------------------------------ resume state
_COUNTERS = (
    "num_timesteps",
    "_n_updates",
    "_episode_num",
    "_n_calls",
    "_current_progress_remaining",
    "exploration_rate",
)
"""SB3's counters a continued ``learn`` reads (``_n_calls``, ``exploration_rate``: DQN only)."""
_REPLAY_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def _plain(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value


def _global_rng_state() -> dict[str, Any]:
    """torch's, numpy's and Python's global generators (SB3 draws from all three), as tensors and numbers."""
    _, keys, pos, has_gauss, gauss = np.random.get_state()
    version, words, gauss_next = random.getstate()
    state: dict[str, Any] = {
        "torch": torch.get_rng_state(),
        "numpy": {
            "keys": torch.from_numpy(keys.astype(np.int64)),
            "pos": int(pos),
            "has_gauss": int(has_gauss),
            "gauss": float(gauss),
        },
        "python": {
            "version": int(version),
            "words": torch.tensor(words, dtype=torch.int64),
            "gauss": gauss_next,
        },
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def _set_global_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    n = state["numpy"]
    np.random.set_state(
        ("MT19937", n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"], n["gauss"])
    )
    p = state["python"]
    random.setstate((p["version"], tuple(int(w) for w in p["words"].tolist()), p["gauss"]))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def _model_state(model: BaseAlgorithm) -> dict[str, Any]:
    """Everything of an SB3 model a continued ``learn`` reads, as tensors and plain values."""
    names, variables = model._get_torch_save_params()
    state: dict[str, Any] = {
        "state_dicts": {n: recursive_getattr(model, n).state_dict() for n in names},
        "variables": {n: recursive_getattr(model, n).detach().cpu().clone() for n in variables},
        "counters": {k: _plain(getattr(model, k)) for k in _COUNTERS if hasattr(model, k)},
        "last_obs": torch.from_numpy(np.array(model._last_obs)),
        "last_episode_starts": torch.from_numpy(np.array(model._last_episode_starts)),
        "ep_info_buffer": [{k: _plain(v) for k, v in e.items()} for e in (model.ep_info_buffer or [])],
        "ep_success_buffer": [_plain(v) for v in (model.ep_success_buffer or [])],
        "action_space_rng": numpy_state(model.action_space.np_random),
    }
    if getattr(model, "_last_original_obs", None) is not None:
        state["last_original_obs"] = torch.from_numpy(np.array(model._last_original_obs))
    if isinstance(model, OffPolicyAlgorithm):
        rb = model.replay_buffer
        n = rb.buffer_size if rb.full else rb.pos
        state["replay"] = {
            "buffer_size": int(rb.buffer_size),
            "pos": int(rb.pos),
            "full": bool(rb.full),
            "arrays": {
                k: torch.from_numpy(np.ascontiguousarray(getattr(rb, k)[:n]))
                for k in _REPLAY_ARRAYS
                if getattr(rb, k, None) is not None
            },
        }
    return state


def _restore_model_state(model: BaseAlgorithm, state: dict[str, Any], where: str) -> None:
    """Put ``_model_state``'s values into a freshly built model of the same config."""
    try:
        for n, sd in state["state_dicts"].items():
            recursive_getattr(model, n).load_state_dict(sd)
        for n, value in state["variables"].items():
            recursive_getattr(model, n).data.copy_(value)
        for k, v in state["counters"].items():
            setattr(model, k, v)
        model._last_obs = state["last_obs"].numpy().copy()
        model._last_episode_starts = state["last_episode_starts"].numpy().copy()
        if "last_original_obs" in state:
            model._last_original_obs = state["last_original_obs"].numpy().copy()
        model.ep_info_buffer = deque(state["ep_info_buffer"], maxlen=model._stats_window_size)
        model.ep_success_buffer = deque(state["ep_success_buffer"], maxlen=model._stats_window_size)
        set_numpy_state(model.action_space.np_random, state["action_space_rng"])
        if "replay" in state:
            rb, saved = model.replay_buffer, state["replay"]
            if saved["buffer_size"] != rb.buffer_size:
                raise ValueError(f"replay capacity {saved['buffer_size']} != {rb.buffer_size}")
            for k, t in saved["arrays"].items():
                target, rows = getattr(rb, k), t.numpy()
                if rows.shape[1:] != target.shape[1:] or rows.dtype != target.dtype:
                    raise ValueError(
                        f"replay {k} is {rows.dtype}{rows.shape[1:]}, not {target.dtype}{target.shape[1:]}"
                    )
                target[: len(rows)] = rows
            rb.pos, rb.full = int(saved["pos"]), bool(saved["full"])
    except (KeyError, TypeError, ValueError, RuntimeError, AttributeError) as e:
        raise CheckpointError(f"{where} does not fit this run's model: {one_line(e)}") from e


class _EpisodeTape(gym.Wrapper):
    """The episode in progress: its deployment and the actions so far. The env is deterministic
    given both, so a checkpoint taken mid-episode puts a fresh env in the same state by replaying
    them (``restore``)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.deployment_id: str | None = None
        self.actions: list[np.ndarray] = []

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        out = self.env.reset(seed=seed, options=options)
        self.deployment_id = self.env.unwrapped.parallel.deployment.id
        self.actions = []
        return out

    def step(self, action: Any) -> Any:
        self.actions.append(np.array(action, copy=True))
        return self.env.step(action)

    def state_dict(self) -> dict[str, Any]:
        return {
            "deployment": self.deployment_id,
            "actions": torch.from_numpy(np.stack(self.actions)) if self.actions else None,
            "rng": numpy_state(self.env.unwrapped.parallel.np_random),
        }

    @staticmethod
    def restore(outer: gym.Env, tape: _EpisodeTape, state: dict[str, Any], where: str) -> np.ndarray:
        """Replay ``state``'s episode through ``outer`` (the env SB3 steps, wrapping ``tape``); its observation."""
        parallel = tape.unwrapped.parallel
        chosen = [d for d in parallel.deployments if d.id == state["deployment"]]
        if not chosen:
            raise CheckpointError(
                f"{where}: its episode's deployment {state['deployment']!r} is not in this run's split."
            )
        obs, _ = outer.reset(options={"deployment": chosen[0]})
        for action in [] if state["actions"] is None else state["actions"].numpy():
            obs, *_ = outer.step(action)
        set_numpy_state(parallel.np_random, state["rng"])
        return obs


class _ForwardToRunLogger(KVWriter):
    """SB3's scalars into our logger: ``train/x`` -> ``losses/x``, others -> ``charts/sb3_<group>_<x>``."""

    def __init__(self, logger: RunLogger) -> None:
        self.logger = logger

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, Any], step: int = 0) -> None:
        scalars = {}
        for key, value in key_values.items():
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                continue
            group, _, leaf = key.partition("/")
            scalars["losses/" + leaf if group == "train" else f"charts/sb3_{group}_{leaf}"] = float(value)
        if scalars:
            self.logger.log(step, scalars)

    def close(self) -> None:
        pass


def _collection_steps(model: BaseAlgorithm) -> int:
    """Env steps SB3 takes between two checks of its total: ``train_freq`` steps of its N envs."""
    return int(model.train_freq.frequency) * model.n_envs  # type: ignore[union-attr]


class _RunCallback(BaseCallback):
    """Episode scalars, periodic evaluation, best-policy selection, and checkpoints at the start of
    a collection (the previous one and its training done: ``SB3Run.checkpoint``)."""

    def __init__(self, run: SB3Run) -> None:
        super().__init__()
        self.run = run
        # a resumed run continues its episodes' sums (one per env)
        self.ep_return = np.array(run.episode[0], dtype=np.float64).reshape(-1)
        self.ep_len = np.array(run.episode[1], dtype=np.int64).reshape(-1)
        run.callback = self
        self.start = 0

    def _on_training_start(self) -> None:
        self.start = self.num_timesteps

    def _on_step(self) -> bool:
        run, steps = self.run, self.num_timesteps
        self.ep_return += np.asarray(self.locals["rewards"], dtype=np.float64)
        self.ep_len += 1
        if steps >= run.state["next_eval"]:
            while run.state["next_eval"] <= steps:
                run.state["next_eval"] += run.cfg.eval_every
            run.evaluate(steps)
        ended = np.flatnonzero(self.locals["dones"])
        if ended.size:  # with several envs: the means over the episodes that ended in this step
            infos = self.locals["infos"]
            run.logger.log(
                steps,
                {
                    "charts/episodic_return": float(self.ep_return[ended].mean()),
                    "charts/episode_length": float(self.ep_len[ended].mean()),
                    "charts/objective": float(np.mean([infos[i]["metrics"]["objective"] for i in ended])),
                    "charts/success": float(np.mean([float(infos[i]["metrics"]["success"]) for i in ended])),
                },
            )
            self.ep_return[ended], self.ep_len[ended] = 0.0, 0
        # SB3 checks the total only between collections (DQN's and TD3's train_freq steps): when
        # the budget ends inside one, stop there
        return steps < run.cfg.total_steps or (steps - self.start) % _collection_steps(self.model) == 0

    def _on_rollout_start(self) -> None:
        run, steps = self.run, int(self.model.num_timesteps)
        if steps >= run.state["next_checkpoint"]:
            while run.state["next_checkpoint"] <= steps:
                run.state["next_checkpoint"] += run.cfg.checkpoint_every
            run.checkpoint()


class SB3Run:
    """One training run of an SB3 baseline on one scenario; see the module docstring for its files."""

    def __init__(
        self, name: str, scenario: str, cfg: SB3Config, seed: int, out_dir: str | os.PathLike[str]
    ) -> None:
        if name not in CONFIGS:
            raise UnknownNameError(f"SB3 baseline ({name!r}) is not one of {list(CONFIGS)}.")
        if not isinstance(cfg, CONFIGS[name]):
            raise ConfigError(f"cfg ({type(cfg).__name__}) must be a {CONFIGS[name].__name__} for {name}.")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"seed ({seed!r}) must be a non-negative integer.")
        self.name, self.scenario, self.cfg, self.seed = name, check_scenario(scenario), cfg, seed
        self.out_dir = pathlib.Path(out_dir)
        train_deps, self.eval_deps = train_eval_split(self.scenario, cfg.eval_deployments)
        self.env = make_train_env(name, cfg, train_deps)
        self.eval_adapter = make_adapter(name, JointEnv(deployments=self.eval_deps))
        self.state: dict[str, Any] = {
            "next_eval": cfg.eval_every,
            "next_checkpoint": cfg.checkpoint_every,
            "best_objective": -1.0,
        }
        self.model: BaseAlgorithm | None = None
        self.logger: RunLogger | None = None
        self.episode: tuple[Any, Any] = ([0.0] * cfg.num_envs, [0] * cfg.num_envs)
        """The returns and lengths so far of the episodes in progress (one per env) when the run
        (re)started."""
        self.callback: _RunCallback | None = None

    LEGACY_FILES: ClassVar[tuple[str, ...]] = ("run_state.pt", "model.zip", "replay.pkl")
    """A run directory of the format before weights-only checkpoints (pickles): never loaded."""

    @property
    def files(self) -> dict[str, pathlib.Path]:
        names = {"checkpoint": "checkpoint.pt", "policy": "policy.pt", "final": "final.pt"}
        return {k: self.out_dir / v for k, v in names.items()}

    def save_policy(self, path: pathlib.Path, info: dict[str, Any] | None = None) -> pathlib.Path:
        steps = int(self.model.num_timesteps)
        info = {"num_timesteps": steps, "seed": self.seed, **(info or {})}
        return save_policy(path, self.name, self.scenario, self.cfg, self.model.policy, info)

    def evaluate(self, steps: int) -> dict[str, float]:
        scalars = evaluate_objective(joint_act(self.name, self.model, self.eval_adapter), self.eval_deps)
        self.logger.log(steps, scalars)
        if scalars["eval/objective"] > self.state["best_objective"]:
            self.state["best_objective"] = scalars["eval/objective"]
            self.save_policy(self.files["policy"], scalars)
        return scalars

    def checkpoint(self) -> None:
        """The whole run, between two collections (see the module docstring), as ``checkpoint.pt``."""
        self.logger.flush()
        returns, lengths = (
            (self.callback.ep_return, self.callback.ep_len) if self.callback is not None else self.episode
        )
        returns = [float(r) for r in np.asarray(returns).reshape(-1)]
        lengths = [int(n) for n in np.asarray(lengths).reshape(-1)]
        if isinstance(self.env, SB3JointVecEnv):  # the whole vector env, episodes in progress included
            episode: dict[str, Any] = {"return": returns, "length": lengths}
            env_state: dict[str, Any] = {"vector": tensors_of(self.env.venv.state_dict())}
        else:
            episode = {"return": returns[0], "length": lengths[0]}
            env_state = self.env.state_dict()
        save_checkpoint(
            self.files["checkpoint"],
            RUN_STATE_KIND,
            {
                "competitor": self.name,
                "scenario": self.scenario,
                "seed": self.seed,
                "config": self.cfg.to_dict(),
                "num_timesteps": int(self.model.num_timesteps),
                "run": dict(self.state),
                "episode": episode,
                "model": _model_state(self.model),
                "env": env_state,
                "rng": _global_rng_state(),
            },
        )

    def _build(self, resume: bool) -> int:
        f = self.files
        for path in f.values():
            remove_stale_temporaries(path)  # of a write that a kill interrupted
        legacy = [n for n in self.LEGACY_FILES if (self.out_dir / n).exists()]
        if (f["checkpoint"].exists() or legacy) and not resume:
            held = "checkpoint.pt" if f["checkpoint"].exists() else ", ".join(legacy)
            raise ConfigError(
                f"out ({str(self.out_dir)!r}) already holds a run ({held}); pass --resume or another --out."
            )
        if resume and not f["checkpoint"].exists() and legacy:
            raise CheckpointError(
                f"out ({str(self.out_dir)!r}) holds an SB3 run of the old format ({', '.join(legacy)}: pickles, "
                "which are not loaded); it cannot be resumed: train again with another --out."
            )
        saved = None
        if resume and f["checkpoint"].exists():
            saved = load_checkpoint(f["checkpoint"], (RUN_STATE_KIND,))
            config = saved.get("config")
            if isinstance(config, dict):  # runs saved before a field existed had its default
                fields = dataclasses.fields(type(self.cfg))
                config = {**{x.name: x.default for x in fields if x.name not in config}, **config}
            theirs = (saved.get("competitor"), saved.get("scenario"), saved.get("seed"), config)
            if theirs != (self.name, self.scenario, self.seed, self.cfg.to_dict()):
                raise CheckpointError(
                    f"checkpoint in {str(self.out_dir)!r} is {theirs[0]} on {theirs[1]}, seed {theirs[2]}, config "
                    f"{theirs[3]}; this run is {self.name} on {self.scenario}, seed {self.seed}, config {self.cfg.to_dict()}."
                )
        self.model = build_model(self.name, self.cfg, self.env, self.seed)
        if saved is None:
            return 0
        where = f"checkpoint ({str(f['checkpoint'])!r})"
        _restore_model_state(self.model, saved["model"], where)
        if int(saved["num_timesteps"]) < self.cfg.total_steps:  # a finished run collects nothing more
            # (and its last checkpoint may follow a collection stopped at the budget, after SB3 stepped
            # the env but before it took the new observation)
            if isinstance(self.env, SB3JointVecEnv):
                try:
                    self.env.venv.load_state_dict(arrays_of(saved["env"]["vector"]))
                except (KeyError, TypeError, ValueError, ConfigError) as e:
                    raise CheckpointError(
                        f"{where}: its env state does not fit this run: {one_line(e)}"
                    ) from e
                if not np.array_equal(self.env.venv.observations, self.model._last_obs):
                    raise CheckpointError(f"{where}: its env state does not give its last observations.")
            else:
                obs = _EpisodeTape.restore(self.model.get_env().envs[0], self.env, saved["env"], where)
                if not np.array_equal(obs, self.model._last_obs[0]):
                    raise CheckpointError(
                        f"{where}: replaying its episode does not give its last observation."
                    )
        for key in self.state:
            self.state[key] = saved["run"][key]
        self.episode = (saved["episode"]["return"], saved["episode"]["length"])
        _set_global_rng_state(saved["rng"])
        return int(saved["num_timesteps"])

    def train(self, resume: bool = False, progress: bool = False) -> pathlib.Path:
        """Train to ``cfg.total_steps`` (continuing a checkpoint in ``out_dir`` if ``resume``); the policy path."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        done = self._build(resume)
        self.logger = RunLogger(self.out_dir, resume_step=done if done else None)
        self.model.set_logger(Logger(folder=None, output_formats=[_ForwardToRunLogger(self.logger)]))
        try:
            remaining = self.cfg.total_steps - done
            if remaining > 0:
                log_interval = 20
                self.model.learn(
                    remaining,
                    callback=_RunCallback(self),
                    log_interval=log_interval,
                    reset_num_timesteps=done == 0,
                    progress_bar=progress,
                )
            steps = int(self.model.num_timesteps)
            if self.state["next_eval"] - self.cfg.eval_every < steps:  # final policy not evaluated yet
                self.evaluate(steps)
            self.save_policy(self.files["final"])
            self.checkpoint()
        finally:
            self.logger.close()
        return self.files["policy"]


def train(
    name: str,
    scenario: str,
    cfg: SB3Config,
    seed: int,
    out_dir: str | os.PathLike[str],
    resume: bool = False,
    progress: bool = False,
) -> pathlib.Path:
    """Train SB3 baseline ``name`` on ``scenario``'s train split; the best policy's path."""
    return SB3Run(name, scenario, cfg, seed, out_dir).train(resume=resume, progress=progress)


def load_policy(name: str, scenario: str, checkpoint: str | os.PathLike[str]) -> JointViewPolicy:
    """A ``Policy`` on the two-agent env from a policy file written by ``train`` (or ``convert_sb3_zip``).

    The file is read with ``torch.load(..., weights_only=True)`` and its weights go into a policy
    built from this module's code; an SB3 ``.zip`` or any pickle is refused (``CheckpointError``).
    """
    _check_name(name)
    scenario = check_scenario(scenario)
    path = str(checkpoint)
    data = load_checkpoint(checkpoint, (POLICY_KIND,))
    if data.get("competitor") != name:
        raise CheckpointError(
            f"policy checkpoint ({path!r}) is a {data.get('competitor')!r} policy; expected {name}."
        )
    deps: list[Deployment] = load_deployments(scenario, "test")
    adapter = make_adapter(name, JointEnv(deployments=deps))
    policy = _policy_from_file(name, data, adapter, path)
    return JointViewPolicy(joint_act(name, policy, adapter), adapter.unwrapped.m)


def _main(argv: list[str] | None = None) -> int:
    """``python -m baselines.sb3_agents convert NAME SCENARIO IN.zip OUT.pt``."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m baselines.sb3_agents")
    sub = parser.add_subparsers(dest="command", required=True)
    conv = sub.add_parser("convert", help="an SB3 .zip -> a weights-only policy file (reads no pickle)")
    conv.add_argument("name", choices=list(CONFIGS))
    conv.add_argument("scenario")
    conv.add_argument("zip")
    conv.add_argument("out")
    args = parser.parse_args(argv)
    try:
        out = convert_sb3_zip(args.name, args.scenario, args.zip, args.out)
    except (CheckpointError, ConfigError, UnknownNameError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
