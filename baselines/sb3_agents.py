"""DQN, TD3 and PPO-Mask: off-the-shelf learners on the paper's joint-view adapters.

Stable-Baselines3 (and sb3-contrib) do all of the learning; this module only picks the space
adapter, the hyperparameters, and wires SB3 to the package's logging, checkpoints and
evaluation.

- ``DQN``: SB3 DQN on ``DiscreteJointActions`` (Discrete(2m x 3): joint action x time in
  {4, 6, 8}), the paper's DQN adaptation. No action masks (the paper uses none; SB3's DQN
  has no masking).
- ``TD3``: SB3 TD3 on ``BoxJointActions`` (Box(-1, 1, (2,)): the first output evenly
  discretised into the 2m joint actions, the second the time), the paper's TD3 adaptation.
- ``PPO-Mask``: sb3-contrib MaskablePPO on ``DiscreteJointActions`` with the env's joint
  masks (repeated over the three times). Not in the paper.

A run writes to ``out_dir``: ``metrics.csv`` and ``tb/`` (``RunLogger``; SB3's own scalars
are forwarded as ``losses/*`` and ``charts/sb3_*``), ``model.zip`` (+ ``replay.pkl`` for the
off-policy two) and ``run_state.pt`` for resume, ``policy.zip`` (the best policy on the
held-out train deployments; what ``train`` returns and the competitor loads) and
``final.zip``. All files are written atomically. Checkpoints are taken at episode ends.

Seeding: SB3's ``seed=`` seeds Python's, numpy's and torch's *global* generators (SB3's
design); with one torch thread a run is reproducible on CPU. A resumed SB3 run continues
from the checkpointed model and replay buffer but is not bit-identical to an uninterrupted
run (the episode in progress, SB3's exploration RNG state and, for PPO, the partial rollout
are not restored).
"""

from __future__ import annotations

import dataclasses
import io
import os
import pathlib
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import KVWriter, Logger
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from baselines.common.budget import config_for_budget
from baselines.common.checkpoint import load_checkpoint, save_checkpoint
from baselines.common.evaluation import JointAct, evaluate_objective
from baselines.common.joint_policy import JointViewPolicy
from baselines.common.logger import RunLogger
from baselines.common.splits import train_eval_split
from drone_charger_marl import constants as C
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.errors import CheckpointError, ConfigError, UnknownNameError
from drone_charger_marl.joint import BoxJointActions, DiscreteJointActions, JointEnv
from drone_charger_marl.standard_set import check_scenario, load_deployments

RUN_STATE_KIND = "sb3-run"


def _positive_int(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"{name} ({value!r}) must be a positive integer.")


def _unit_interval(name: str, value: Any, closed_low: bool = False) -> None:
    ok = (0 <= value <= 1) if closed_low else (0 < value <= 1)
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not ok:
        raise ConfigError(f"{name} ({value!r}) must be in {'[0' if closed_low else '(0'}, 1].")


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

    def __post_init__(self) -> None:
        for name in ("total_steps", "eval_every", "eval_deployments", "checkpoint_every"):
            _positive_int(name, getattr(self, name))
        if self.reward not in ("paper", "sparse"):
            raise ConfigError(f"reward ({self.reward!r}) must be 'paper' or 'sparse'.")
        if (
            not isinstance(self.hidden, tuple)
            or not self.hidden
            or not all(isinstance(w, int) and not isinstance(w, bool) and w > 0 for w in self.hidden)
        ):
            raise ConfigError(f"hidden ({self.hidden!r}) must be a non-empty tuple of positive integers.")
        _unit_interval("gamma", self.gamma)
        _unit_interval("learning_rate", self.learning_rate)
        if self.device not in ("cpu", "cuda", "auto"):
            raise ConfigError(f"device ({self.device!r}) must be one of ('cpu', 'cuda', 'auto').")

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
    """Env steps per gradient step (SB3 default)."""
    target_update_interval: int = 1_000
    """Env steps between hard target-network copies (SB3: 1e4, too slow for 2e5-step budgets)."""
    exploration_fraction: float = 0.3
    """Fraction of training over which epsilon decays linearly from 1 to ``exploration_final_eps``."""
    exploration_final_eps: float = 0.05
    """Final epsilon (SB3 default)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("buffer_size", "learning_starts", "batch_size", "train_freq", "target_update_interval"):
            _positive_int(name, getattr(self, name))
        _unit_interval("exploration_fraction", self.exploration_fraction)
        _unit_interval("exploration_final_eps", self.exploration_final_eps, closed_low=True)

    def algo_kwargs(self) -> dict[str, Any]:
        return dict(
            learning_rate=self.learning_rate,
            buffer_size=self.buffer_size,
            learning_starts=self.learning_starts,
            batch_size=self.batch_size,
            gamma=self.gamma,
            train_freq=self.train_freq,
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

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("buffer_size", "learning_starts", "batch_size", "policy_delay"):
            _positive_int(name, getattr(self, name))
        for name in ("action_noise", "target_policy_noise", "target_noise_clip"):
            if not isinstance(getattr(self, name), (int, float)) or getattr(self, name) < 0:
                raise ConfigError(f"{name} ({getattr(self, name)!r}) must be a number >= 0.")
        _unit_interval("tau", self.tau)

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
            action_noise=NormalActionNoise(np.zeros(2), np.full(2, self.action_noise)),
            policy_kwargs={"net_arch": list(self.hidden)},
        )


@dataclasses.dataclass(frozen=True)
class MaskablePPOConfig(SB3Config):
    """sb3-contrib MaskablePPO on Discrete(2m x 3) with the env's masks. SB3 defaults otherwise."""

    algo: ClassVar[str] = "PPO-Mask"
    learning_rate: float = 3e-4
    """Adam learning rate (SB3 default)."""
    n_steps: int = 2048
    """Env steps per rollout (SB3 default)."""
    batch_size: int = 64
    """Mini-batch size of the PPO epochs (SB3 default)."""
    n_epochs: int = 10
    """Passes over each rollout (SB3 default)."""
    gae_lambda: float = 0.95
    """GAE lambda (SB3 default)."""
    clip_range: float = 0.2
    """PPO ratio clip (SB3 default)."""
    ent_coef: float = 0.01
    """Entropy bonus (SB3: 0; 0.01 keeps 24-48 actions explored)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("n_steps", "batch_size", "n_epochs"):
            _positive_int(name, getattr(self, name))
        _unit_interval("gae_lambda", self.gae_lambda, closed_low=True)
        _unit_interval("clip_range", self.clip_range)
        if not isinstance(self.ent_coef, (int, float)) or self.ent_coef < 0:
            raise ConfigError(f"ent_coef ({self.ent_coef!r}) must be a number >= 0.")

    def algo_kwargs(self) -> dict[str, Any]:
        return dict(
            learning_rate=self.learning_rate,
            n_steps=self.n_steps,
            batch_size=self.batch_size,
            n_epochs=self.n_epochs,
            gamma=self.gamma,
            gae_lambda=self.gae_lambda,
            clip_range=self.clip_range,
            ent_coef=self.ent_coef,
            policy_kwargs={"net_arch": list(self.hidden)},
        )


CONFIGS: dict[str, type[SB3Config]] = {"DQN": DQNConfig, "TD3": TD3Config, "PPO-Mask": MaskablePPOConfig}
"""Competitor name -> config class."""

BUDGET_LENGTHS: dict[str, dict[str, int]] = {
    "smoke": {
        "eval_every": 500,
        "checkpoint_every": 200,
        "eval_deployments": 3,
        "learning_starts": 100,
        "n_steps": 128,
        "batch_size": 32,
        "buffer_size": 5_000,
        "target_update_interval": 100,
    },
    "cpu": {},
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
    from sb3_contrib import MaskablePPO
    from stable_baselines3 import DQN, TD3

    return {"DQN": DQN, "TD3": TD3, "PPO-Mask": MaskablePPO}[name]


def make_adapter(name: str, env: JointEnv) -> gym.ActionWrapper:
    """The paper's space adapter of baseline ``name`` around a joint view."""
    if name == "TD3":
        return BoxJointActions(env)
    return DiscreteJointActions(env, times=C.DQN_TIMES)


def joint_act(name: str, model: BaseAlgorithm, adapter: gym.ActionWrapper) -> JointAct:
    """The deterministic joint-view act function of a trained SB3 model."""
    masked = name == "PPO-Mask"
    reps = len(C.DQN_TIMES)

    def act(obs: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
        kwargs = {"action_masks": np.repeat(np.asarray(mask, dtype=bool), reps)} if masked else {}
        raw, _ = model.predict(obs, deterministic=True, **kwargs)
        return adapter.action(raw)

    return act


# ------------------------------------------------------------------------------ files
def _atomic_write(path: pathlib.Path, write: Any) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    buf = io.BytesIO()
    write(buf)
    with open(tmp, "wb") as f:
        f.write(buf.getvalue())
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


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


class _RunCallback(BaseCallback):
    """Episode scalars, periodic evaluation, best-policy selection and checkpoints at episode ends."""

    def __init__(self, run: SB3Run) -> None:
        super().__init__()
        self.run = run
        self.ep_return = 0.0
        self.ep_len = 0

    def _on_step(self) -> bool:
        run, steps = self.run, self.num_timesteps
        self.ep_return += float(self.locals["rewards"][0])
        self.ep_len += 1
        if steps >= run.state["next_eval"]:
            run.state["next_eval"] += run.cfg.eval_every
            run.evaluate(steps)
        if self.locals["dones"][0]:
            m = self.locals["infos"][0]["metrics"]
            run.logger.log(
                steps,
                {
                    "charts/episodic_return": self.ep_return,
                    "charts/episode_length": self.ep_len,
                    "charts/objective": m["objective"],
                    "charts/success": float(m["success"]),
                },
            )
            self.ep_return, self.ep_len = 0.0, 0
            if steps >= run.state["next_checkpoint"]:
                while run.state["next_checkpoint"] <= steps:
                    run.state["next_checkpoint"] += run.cfg.checkpoint_every
                run.checkpoint()
        return True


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
        self.env = make_adapter(name, JointEnv(deployments=train_deps, reward=cfg.reward))
        self.eval_adapter = make_adapter(name, JointEnv(deployments=self.eval_deps))
        self.state: dict[str, Any] = {
            "next_eval": cfg.eval_every,
            "next_checkpoint": cfg.checkpoint_every,
            "best_objective": -1.0,
        }
        self.model: BaseAlgorithm | None = None
        self.logger: RunLogger | None = None

    @property
    def files(self) -> dict[str, pathlib.Path]:
        names = {
            "model": "model.zip",
            "replay": "replay.pkl",
            "state": "run_state.pt",
            "policy": "policy.zip",
            "final": "final.zip",
        }
        return {k: self.out_dir / v for k, v in names.items()}

    def evaluate(self, steps: int) -> dict[str, float]:
        scalars = evaluate_objective(joint_act(self.name, self.model, self.eval_adapter), self.eval_deps)
        self.logger.log(steps, scalars)
        if scalars["eval/objective"] > self.state["best_objective"]:
            self.state["best_objective"] = scalars["eval/objective"]
            _atomic_write(self.files["policy"], self.model.save)
        return scalars

    def checkpoint(self) -> None:
        self.logger.flush()
        _atomic_write(self.files["model"], self.model.save)
        if isinstance(self.model, OffPolicyAlgorithm):
            _atomic_write(self.files["replay"], self.model.save_replay_buffer)
        save_checkpoint(
            self.files["state"],
            RUN_STATE_KIND,
            {
                "competitor": self.name,
                "scenario": self.scenario,
                "seed": self.seed,
                "config": self.cfg.to_dict(),
                "num_timesteps": int(self.model.num_timesteps),
                **self.state,
            },
        )

    def _build(self, resume: bool) -> int:
        algo = _algo_class(self.name)
        f = self.files
        if f["state"].exists() and not resume:
            raise ConfigError(
                f"out ({str(self.out_dir)!r}) already holds a run (run_state.pt); pass --resume or another --out."
            )
        if resume and f["state"].exists():
            saved = load_checkpoint(f["state"], (RUN_STATE_KIND,))
            if (
                saved["competitor"] != self.name
                or saved["scenario"] != self.scenario
                or saved["config"] != self.cfg.to_dict()
            ):
                raise CheckpointError(
                    f"checkpoint in {str(self.out_dir)!r} is {saved['competitor']} on {saved['scenario']} with "
                    f"config {saved['config']}; this run is {self.name} on {self.scenario} with {self.cfg.to_dict()}."
                )
            self.model = algo.load(f["model"], env=self.env, device=self.cfg.device)
            if isinstance(self.model, OffPolicyAlgorithm):
                self.model.load_replay_buffer(f["replay"])
            for key in self.state:
                self.state[key] = saved[key]
            return int(saved["num_timesteps"])
        policy = "MlpPolicy"
        self.model = algo(
            policy, self.env, seed=self.seed, device=self.cfg.device, verbose=0, **self.cfg.algo_kwargs()
        )
        return 0

    def train(self, resume: bool = False, progress: bool = False) -> pathlib.Path:
        """Train to ``cfg.total_steps`` (continuing a checkpoint in ``out_dir`` if ``resume``); the policy path."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        done = self._build(resume)
        self.logger = RunLogger(self.out_dir, resume_step=done if done else None)
        self.model.set_logger(Logger(folder=None, output_formats=[_ForwardToRunLogger(self.logger)]))
        try:
            remaining = self.cfg.total_steps - done
            if remaining > 0:
                log_interval = 1 if self.name == "PPO-Mask" else 20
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
            _atomic_write(self.files["final"], self.model.save)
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
    """A ``Policy`` on the two-agent env from an SB3 model file written by ``train``."""
    if name not in CONFIGS:
        raise UnknownNameError(f"SB3 baseline ({name!r}) is not one of {list(CONFIGS)}.")
    path = pathlib.Path(checkpoint)
    if not path.is_file():
        raise CheckpointError(f"checkpoint ({str(path)!r}) does not exist or is not a file.")
    deps: list[Deployment] = load_deployments(check_scenario(scenario), "test")
    adapter = make_adapter(name, JointEnv(deployments=deps))
    try:
        model = _algo_class(name).load(path, device="cpu")
    except (ValueError, KeyError, OSError, RuntimeError) as e:
        raise CheckpointError(f"checkpoint ({str(path)!r}) is not an SB3 {name} model: {e}") from e
    if model.observation_space.shape != adapter.observation_space.shape or (
        model.action_space != adapter.action_space
    ):
        raise CheckpointError(
            f"checkpoint ({str(path)!r}) has observation {model.observation_space.shape} / action "
            f"{model.action_space}; scenario {scenario} needs {adapter.observation_space.shape} / "
            f"{adapter.action_space}."
        )
    return JointViewPolicy(joint_act(name, model, adapter), adapter.unwrapped.m)
