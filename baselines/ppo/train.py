"""A PPO run on one scenario's train split: rollouts, updates, evaluation, logs, checkpoints, resume.

Files in ``out_dir``: ``metrics.csv`` + ``tb/`` (``RunLogger``: ``charts/`` per rollout, ``losses/``
per update, ``eval/`` per evaluation), ``checkpoint.pt`` (the whole run: networks, optimiser,
observation normaliser, generators, the vector env's state with its episodes in progress, the
episode sums, counters), ``policy.pt`` (the best policy on the held-out train deployments: what
``train`` returns) and ``final.pt``. Checkpoints fall at rollout boundaries, after the update, so a
resumed run repeats the uninterrupted one exactly (on CPU).

Budget: every rollout is ``num_envs x n_steps`` env steps except the last, which is cut (fewer
rows, and a last row of only the envs still needed) so that the run takes exactly ``total_steps``.

Env options: the vector env is built with the config's ``reward``, ``observation`` and training
deployments (``train_distribution``, ``baselines.common.splits``); the held-out evaluation uses the
same observation. With ``reward="rate"``, rho starts at ``rate_init`` and after each rollout in
which episodes ended becomes ``(1 - rate_step) rho + rate_step x`` their mean objective (Dinkelbach's
update for ``rate_step = 1``); it is logged as ``charts/rate`` and saved in the checkpoint.
"""

from __future__ import annotations

import math
import os
import pathlib
import time
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from baselines.common.checkpoint import load_checkpoint, remove_stale_temporaries, save_checkpoint
from baselines.common.device import select_device
from baselines.common.evaluation import evaluate_objective
from baselines.common.logger import RunLogger
from baselines.common.seeding import make_generators
from baselines.common.splits import train_eval_split
from baselines.ppo.agent import PPOAgent
from baselines.ppo.config import PPOConfig
from baselines.ppo.networks import ActionLayout
from baselines.ppo.rollout import Collector, RolloutBuffer
from drone_charger_marl.errors import CheckpointError, ConfigError
from drone_charger_marl.reward import RewardConfig
from drone_charger_marl.standard_set import check_scenario
from drone_charger_marl.vector import JointVectorEnv

RUN_KIND = "ppo-run"
POLICY_KIND = "ppo-policy"


class PPORun:
    """One run of competitor ``name`` (HPPO / PPO-Mask) on ``scenario``'s train split."""

    def __init__(
        self,
        name: str,
        scenario: str,
        cfg: PPOConfig,
        seed: int,
        out_dir: str | os.PathLike[str],
        device: str = "cpu",
    ) -> None:
        if not isinstance(cfg, PPOConfig):
            raise ConfigError(f"cfg ({type(cfg).__name__}) must be a PPOConfig.")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"seed ({seed!r}) must be a non-negative integer.")
        self.name, self.scenario, self.cfg, self.seed = name, check_scenario(scenario), cfg, seed
        self.out_dir = pathlib.Path(out_dir)
        self.device = select_device("cpu" if device == "auto" else device)
        train_deps, self.eval_deps = train_eval_split(
            self.scenario, cfg.eval_deployments, cfg.train_distribution, cfg.generator_deployments
        )
        self.venv = JointVectorEnv(
            num_envs=cfg.num_envs,
            deployments=train_deps,
            reward_config=RewardConfig(kind=cfg.reward, rate=cfg.rate_init),
            observation=cfg.observation,
        )
        self.m = self.venv.m
        self.obs_dim = int(self.venv.single_observation_space.shape[0])
        self.layout = ActionLayout.from_config(cfg, self.m, train_deps[0].params)
        self.gens = make_generators(seed)
        self.agent = PPOAgent(self.obs_dim, self.layout, cfg, self.gens.torch, self.device)
        self.buffer = RolloutBuffer(cfg.n_steps, cfg.num_envs, self.obs_dim, self.layout, self.device)
        self.collector = Collector(self.venv, self.agent, cfg.reward_scale)
        self.counters: dict[str, Any] = {
            "steps": 0,
            "updates": 0,
            "episodes": 0,
            "best_objective": -1.0,
            "next_eval": cfg.eval_every,
            "next_checkpoint": cfg.checkpoint_every,
            "last_eval": -1,
        }
        if cfg.reward == "rate":
            self.counters["rate"] = float(cfg.rate_init)
        self.logger: RunLogger | None = None

    @property
    def files(self) -> dict[str, pathlib.Path]:
        return {k: self.out_dir / f"{k}.pt" for k in ("checkpoint", "policy", "final")}

    # ------------------------------------------------------------------------------ evaluation
    def greedy(self, obs: Any, mask: Any) -> tuple[int, Any]:
        a_dis, times = self.agent.greedy(obs, mask)
        return int(a_dis[0]), times[0].astype("float32")

    def evaluate(self) -> dict[str, float]:
        c = self.counters
        scalars = evaluate_objective(self.greedy, self.eval_deps, observation=self.cfg.observation)
        self.logger.log(c["steps"], scalars)
        c["last_eval"] = c["steps"]
        if scalars["eval/objective"] > c["best_objective"]:
            c["best_objective"] = scalars["eval/objective"]
            self.save_policy(self.files["policy"])
        return scalars

    # ------------------------------------------------------------------------------ files
    def save_policy(self, path: pathlib.Path) -> None:
        """The acting weights (actor + observation normaliser) and what rebuilds them."""
        save_checkpoint(
            path,
            POLICY_KIND,
            {
                "competitor": self.name,
                "scenario": self.scenario,
                "config": self.cfg.to_dict(),
                "obs_dim": self.obs_dim,
                "m": self.m,
                "actor": {k: v.cpu() for k, v in self.agent.actor.state_dict().items()},
                "obs_norm": {k: v.cpu() for k, v in self.agent.normalizer.state_dict().items()},
                "steps": self.counters["steps"],
            },
        )

    def checkpoint(self) -> None:
        self.logger.flush()
        save_checkpoint(
            self.files["checkpoint"],
            RUN_KIND,
            {
                "competitor": self.name,
                "scenario": self.scenario,
                "seed": self.seed,
                "config": self.cfg.to_dict(),
                "agent": self.agent.state_dict(),
                "gens": self.gens.state_dict(),
                "collector": self.collector.state_dict(),
                "counters": dict(self.counters),
            },
        )

    def _resume(self) -> bool:
        path = self.files["checkpoint"]
        if not path.exists():
            return False
        saved = load_checkpoint(path, (RUN_KIND,))
        theirs = (
            saved.get("competitor"),
            saved.get("scenario"),
            saved.get("seed"),
            _config(saved.get("config")),
        )
        if theirs != (self.name, self.scenario, self.seed, self.cfg.to_dict()):
            raise CheckpointError(
                f"checkpoint {str(path)!r} is {theirs[0]} on {theirs[1]}, seed {theirs[2]}, config {theirs[3]}; "
                f"this run is {self.name} on {self.scenario}, seed {self.seed}, config {self.cfg.to_dict()}."
            )
        try:
            self.agent.load_state_dict(saved["agent"])
            self.gens.load_state_dict(saved["gens"])
            self.collector.load_state_dict(saved["collector"])
        except (KeyError, RuntimeError, ValueError, ConfigError) as e:
            raise CheckpointError(f"checkpoint {str(path)!r} does not fit this run: {e}") from e
        self.counters.update(saved["counters"])
        if "rate" in self.counters:
            self.venv.set_rate(self.counters["rate"])
        return True

    # ------------------------------------------------------------------------------ the run
    def iterate(self) -> tuple[int, dict[str, float], dict[str, float]]:
        """One rollout (cut to the steps left of ``total_steps``) and its update: (env steps taken,
        the scalars to log, wall seconds of ``collect`` and ``update``)."""
        c, cfg = self.counters, self.cfg
        remaining = cfg.total_steps - c["steps"]
        rows = min(cfg.n_steps, math.ceil(remaining / cfg.num_envs))
        last = min(cfg.num_envs, remaining - (rows - 1) * cfg.num_envs)  # envs of the last row
        t0 = time.perf_counter()
        taken, episodes = self.collector.collect(self.buffer, rows, last, self.gens.numpy)
        t1 = time.perf_counter()
        losses = self.agent.update(self.buffer.flat(cfg.gamma, cfg.gae_lambda), self.gens.numpy)
        t2 = time.perf_counter()
        c["steps"] += taken
        c["updates"] += 1
        scalars = {**episodes.scalars(), **losses}
        if "rate" in c:
            scalars["charts/rate"] = self.update_rate(episodes.objectives)
        c["episodes"] += int(scalars["charts/episodes"])
        return taken, scalars, {"collect": t1 - t0, "update": t2 - t1}

    def update_rate(self, objectives: list[Any]) -> float:
        """Dinkelbach's step for ``reward="rate"``: rho moves ``rate_step`` of the way to the mean
        objective of the episodes that ended in the rollout (unchanged when none did); the new rho."""
        c = self.counters
        if objectives:
            mean = float(np.concatenate(objectives).mean())
            c["rate"] = (1.0 - self.cfg.rate_step) * c["rate"] + self.cfg.rate_step * mean
            self.venv.set_rate(c["rate"])
        return c["rate"]

    def train(self, resume: bool = False, progress: bool = False) -> pathlib.Path:
        """Train to ``cfg.total_steps`` (continuing ``out_dir``'s checkpoint if ``resume``); the policy path."""
        f, c, cfg = self.files, self.counters, self.cfg
        for path in f.values():
            remove_stale_temporaries(path)
        if f["checkpoint"].exists() and not resume:
            raise ConfigError(
                f"out ({str(self.out_dir)!r}) already holds a run (checkpoint.pt); pass --resume or another --out."
            )
        self.out_dir.mkdir(parents=True, exist_ok=True)
        resumed = resume and self._resume()
        if resumed and c["steps"] >= cfg.total_steps:
            return f["policy"]  # a finished run: its policy, nothing retrained or rewritten
        if not resumed:
            self.collector.start(self.seed)
        self.logger = RunLogger(self.out_dir, resume_step=c["steps"] if resumed else None)
        bar = tqdm(total=cfg.total_steps, initial=c["steps"], disable=not progress, unit="step")
        try:
            t0, s0 = time.perf_counter(), c["steps"]
            while c["steps"] < cfg.total_steps:
                taken, scalars, _ = self.iterate()
                speed = (c["steps"] - s0) / max(time.perf_counter() - t0, 1e-9)
                self.logger.log(c["steps"], {**scalars, "charts/steps_per_second": speed})
                bar.update(taken)
                if c["steps"] >= c["next_eval"]:
                    while c["next_eval"] <= c["steps"]:
                        c["next_eval"] += cfg.eval_every
                    self.evaluate()
                if c["steps"] >= c["next_checkpoint"] and c["steps"] < cfg.total_steps:
                    while c["next_checkpoint"] <= c["steps"]:
                        c["next_checkpoint"] += cfg.checkpoint_every
                    self.checkpoint()
            bar.close()
            if c["last_eval"] != c["steps"]:
                self.evaluate()
            self.save_policy(f["final"])
            self.checkpoint()
        finally:
            self.logger.close()
        return f["policy"]


def _config(saved: Any) -> Any:
    """A checkpoint's config with the fields added since it was written at their defaults (so a run
    started before a new option resumes), or the raw value when it is not a config."""
    try:
        return PPOConfig.from_dict(saved).to_dict()
    except (ConfigError, TypeError, AttributeError):
        return saved


def train(
    name: str,
    scenario: str,
    cfg: PPOConfig,
    seed: int,
    out_dir: str | os.PathLike[str],
    device: str = "cpu",
    resume: bool = False,
    progress: bool = False,
) -> pathlib.Path:
    """Train competitor ``name`` (a PPO configuration) on ``scenario``; the best policy's path."""
    return PPORun(name, scenario, cfg, seed, out_dir, device).train(resume=resume, progress=progress)
