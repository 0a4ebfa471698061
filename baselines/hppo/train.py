"""An HPPO training run: rollouts of whole episodes, PPO updates, evaluation, checkpoints, resume.

Files in ``out_dir``: ``metrics.csv`` + ``tb/`` (``RunLogger``), ``checkpoint.pt`` (the whole
run: networks, optimiser, generators, the env's deployment RNG, counters; written after the
rollout that crosses each ``checkpoint_every``), ``policy.pt`` (the best policy on the held-out
train deployments: what ``train`` returns) and ``final.pt``. Rollouts end at episode ends, so
a checkpoint needs no mid-episode state and a resumed run repeats the uninterrupted one
exactly (on CPU).

With ``num_envs > 1`` rollouts come from one ``JointVectorEnv``: every rollout starts by
resetting all envs, each env contributes whole episodes, and an env whose episode ends after
the rollout holds ``n_steps`` steps stops contributing (the episode it then starts is stepped
with the others but discarded, uncounted). A rollout again ends with no episode in progress
that is kept, and the checkpoint stores every env's deployment-draw state, so resume is exact
on this path too.
"""

from __future__ import annotations

import os
import pathlib
import time
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from baselines.common.checkpoint import load_checkpoint, save_checkpoint
from baselines.common.evaluation import evaluate_objective
from baselines.common.logger import RunLogger
from baselines.common.seeding import make_generators, numpy_state, set_numpy_state
from baselines.common.splits import train_eval_split
from baselines.common.time_map import TimeMap
from baselines.hppo.config import HPPOConfig
from baselines.hppo.ppo import HPPOAgent, Rollout
from drone_charger_marl.errors import CheckpointError, ConfigError
from drone_charger_marl.joint import JointEnv
from drone_charger_marl.standard_set import check_scenario
from drone_charger_marl.vector import JointVectorEnv

RUN_KIND = "hppo-run"
POLICY_KIND = "hppo-policy"


def _sans_length(config: dict[str, Any]) -> dict[str, Any]:
    """A config without ``total_steps``: a run may be resumed to a longer length."""
    return {k: v for k, v in config.items() if k != "total_steps"}


class HPPORun:
    """One HPPO run on one scenario's train split (held-out deployments for evaluation)."""

    def __init__(self, scenario: str, cfg: HPPOConfig, seed: int, out_dir: str | os.PathLike[str]) -> None:
        if not isinstance(cfg, HPPOConfig):
            raise ConfigError(f"cfg ({type(cfg).__name__}) must be an HPPOConfig.")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"seed ({seed!r}) must be a non-negative integer.")
        self.scenario, self.cfg, self.seed = check_scenario(scenario), cfg, seed
        self.out_dir = pathlib.Path(out_dir)
        train_deps, self.eval_deps = train_eval_split(self.scenario, cfg.eval_deployments)
        self.env: JointEnv | None = None
        self.venv: JointVectorEnv | None = None
        if cfg.num_envs == 1:
            self.env = JointEnv(deployments=train_deps, reward=cfg.reward)
            self.m, space = self.env.m, self.env.observation_space
        else:
            self.venv = JointVectorEnv(num_envs=cfg.num_envs, deployments=train_deps, reward=cfg.reward)
            self.m, space = self.venv.m, self.venv.single_observation_space
        self.times = TimeMap.from_params(self.m, train_deps[0].params)
        self.obs_dim = int(space.shape[0])
        self.gens = make_generators(seed)
        self.agent = HPPOAgent(self.obs_dim, 2 * self.m, cfg, self.gens.torch)
        self.counters = {
            "steps": 0,
            "episodes": 0,
            "updates": 0,
            "best_objective": -1.0,
            "next_eval": cfg.eval_every,
            "next_checkpoint": cfg.checkpoint_every,
        }
        self._env_rng: Any = None
        self.logger: RunLogger | None = None

    # ----------------------------------------------------------------------- acting
    def greedy(self, obs: Any, mask: Any) -> tuple[int, Any]:
        k, u = self.agent.greedy(obs, mask)
        return k, [self.times.to_time(k, u)]

    def _collect(self) -> Rollout:
        """Whole episodes (each starts with a reset) until ``n_steps`` or the end of training."""
        ro, c = Rollout(), self.counters
        ep_return, ep_len = 0.0, 0
        obs, info = self.env.reset()
        while True:
            mask = info["action_mask"]
            k, u, logp_d, logp_c, v = self.agent.sample(obs, mask)
            next_obs, reward, term, trunc, info = self.env.step((k, [self.times.to_time(k, u)]))
            for name, val in (
                ("obs", obs),
                ("mask", mask.astype(bool)),
                ("k", k),
                ("u", u),
                ("logp_d", logp_d),
                ("logp_c", logp_c),
                ("value", v),
                ("reward", reward),
                ("terminal", term),
            ):
                getattr(ro, name).append(val)
            ro.episode_end.append(term or trunc)
            ro.bootstrap.append(self.agent.value(next_obs) if trunc and not term else 0.0)
            c["steps"] += 1
            ep_return += reward
            ep_len += 1
            obs = next_obs
            if term or trunc:
                m = info["metrics"]
                c["episodes"] += 1
                self.logger.log(
                    c["steps"],
                    {
                        "charts/episodic_return": ep_return,
                        "charts/episode_length": ep_len,
                        "charts/objective": m["objective"],
                        "charts/success": float(m["success"]),
                    },
                )
                ep_return, ep_len = 0.0, 0
                if len(ro) >= self.cfg.n_steps or c["steps"] >= self.cfg.total_steps:
                    return ro
                obs, info = self.env.reset()

    def _log_episode(self, ep_return: float, ep_len: int, objective: float, success: bool) -> None:
        self.logger.log(
            self.counters["steps"],
            {
                "charts/episodic_return": ep_return,
                "charts/episode_length": ep_len,
                "charts/objective": objective,
                "charts/success": float(success),
            },
        )

    def _collect_vector(self) -> Rollout:
        """``_collect`` on ``num_envs`` envs at once: whole episodes per env, stored env by env."""
        c, cfg, venv = self.counters, self.cfg, self.venv
        b = venv.num_envs
        obs, info = venv.reset()  # no seed: each env's deployment stream continues
        mask = info["action_mask"].astype(bool)
        collecting = np.ones(b, dtype=bool)
        active = np.ones(b, dtype=bool)  # False on an env's autoreset step (NEXT_STEP)
        ep_return, ep_len = np.zeros(b), np.zeros(b, dtype=np.int64)
        kept, steps = 0, []
        while collecting.any():
            sample_mask = mask.copy()
            sample_mask[~mask.any(axis=1)] = True  # rows at an episode's end: their action is ignored
            k, u, logp_d, logp_c, v = self.agent.sample_batch(obs, sample_mask)
            next_obs, reward, term, trunc, info = venv.step((k, self.times.to_times(k, u)[:, None]))
            keep = collecting & active
            ended = term | trunc
            bootstrap = np.zeros(b)
            cut = keep & trunc & ~term
            if cut.any():
                bootstrap[cut] = self.agent.value_batch(next_obs[cut])
            steps.append((obs, mask, k, u, logp_d, logp_c, v, reward, term, ended, bootstrap, keep))
            n_keep = int(keep.sum())
            c["steps"] += n_keep
            kept += n_keep
            ep_return += np.where(keep, reward, 0.0)
            ep_len += keep
            finished = np.flatnonzero(keep & ended)
            if finished.size:
                metrics = info["metrics"]
                for i in finished.tolist():
                    c["episodes"] += 1
                    self._log_episode(
                        float(ep_return[i]), int(ep_len[i]), metrics["objective"][i], metrics["success"][i]
                    )
                ep_return[finished], ep_len[finished] = 0.0, 0
                if kept >= cfg.n_steps or c["steps"] >= cfg.total_steps:
                    collecting[finished] = False
            active = ~ended
            obs, mask = next_obs, info["action_mask"].astype(bool)
        select = np.stack([s[-1] for s in steps], axis=1)  # (B, T): env-major, each env's whole episodes

        def take(j: int) -> np.ndarray:
            return np.swapaxes(np.stack([s[j] for s in steps]), 0, 1)[select]

        fields = ("obs", "mask", "k", "u", "logp_d", "logp_c", "value", "reward", "terminal", "episode_end")
        ro = Rollout()
        for j, name in enumerate(fields):
            arr = take(j)
            setattr(ro, name, list(arr) if arr.ndim > 1 else arr.tolist())
        ro.bootstrap = take(10).tolist()
        return ro

    # ----------------------------------------------------------------------- run state
    def evaluate(self) -> dict[str, float]:
        c = self.counters
        scalars = evaluate_objective(self.greedy, self.eval_deps)
        self.logger.log(c["steps"], scalars)
        if scalars["eval/objective"] > c["best_objective"]:
            c["best_objective"] = scalars["eval/objective"]
            self.save_policy(self.out_dir / "policy.pt")
        return scalars

    def save_policy(self, path: pathlib.Path) -> None:
        save_checkpoint(
            path,
            POLICY_KIND,
            {
                "scenario": self.scenario,
                "config": self.cfg.to_dict(),
                "obs_dim": self.obs_dim,
                "m": self.m,
                "actor": self.agent.actor.state_dict(),
                "steps": self.counters["steps"],
            },
        )

    def checkpoint(self) -> None:
        self.logger.flush()
        save_checkpoint(
            self.out_dir / "checkpoint.pt",
            RUN_KIND,
            {
                "scenario": self.scenario,
                "seed": self.seed,
                "config": self.cfg.to_dict(),
                "agent": self.agent.state_dict(),
                "gens": self.gens.state_dict(),
                "env_rng": self._env_state(),
                "counters": dict(self.counters),
            },
        )

    def _env_state(self) -> Any:
        if self.venv is not None:
            return self.venv.sampler.state_dict()
        return numpy_state(self.env.parallel.np_random)

    def _resume(self) -> bool:
        path = self.out_dir / "checkpoint.pt"
        if not path.exists():
            return False
        saved = load_checkpoint(path, (RUN_KIND,))
        if (
            saved["scenario"] != self.scenario
            or _sans_length(HPPOConfig.from_dict(saved["config"]).to_dict())
            != _sans_length(self.cfg.to_dict())
            or (saved["seed"] != self.seed)
        ):
            raise CheckpointError(
                f"checkpoint {str(path)!r} is scenario {saved['scenario']}, seed {saved['seed']}, config "
                f"{saved['config']}; this run is {self.scenario}, seed {self.seed}, config {self.cfg.to_dict()}."
            )
        self.agent.load_state_dict(saved["agent"])
        self.gens.load_state_dict(saved["gens"])
        self.counters.update(saved["counters"])
        self._env_rng = saved["env_rng"]
        return True

    def train(self, resume: bool = False, progress: bool = False) -> pathlib.Path:
        """Train to ``cfg.total_steps`` (continuing ``out_dir``'s checkpoint if ``resume``); the policy path."""
        if (self.out_dir / "checkpoint.pt").exists() and not resume:
            raise ConfigError(
                f"out ({str(self.out_dir)!r}) already holds a run (checkpoint.pt); pass --resume or another --out."
            )
        self.out_dir.mkdir(parents=True, exist_ok=True)
        resumed = resume and self._resume()
        c, cfg = self.counters, self.cfg
        self.logger = RunLogger(self.out_dir, resume_step=c["steps"] if resumed else None)
        try:
            # Seeds the deployment draws (vector env i: seed + i); every episode starts with a reset.
            if self.venv is not None:
                self.venv.reset(seed=self.seed)
                if self._env_rng is not None:
                    self.venv.sampler.load_state_dict(self._env_rng)
            else:
                self.env.reset(seed=self.seed)
                if self._env_rng is not None:
                    set_numpy_state(self.env.parallel.np_random, self._env_rng)
            bar = tqdm(total=cfg.total_steps, initial=c["steps"], disable=not progress, unit="step")
            t0, s0 = time.perf_counter(), c["steps"]
            while c["steps"] < cfg.total_steps:
                before = c["steps"]
                ro = self._collect() if self.venv is None else self._collect_vector()
                losses = self.agent.update(ro, self.gens.numpy)
                c["updates"] += 1
                bar.update(c["steps"] - before)
                speed = (c["steps"] - s0) / max(time.perf_counter() - t0, 1e-9)
                self.logger.log(c["steps"], {**losses, "charts/steps_per_second": speed})
                if c["steps"] >= c["next_eval"]:
                    while c["next_eval"] <= c["steps"]:
                        c["next_eval"] += cfg.eval_every
                    self.evaluate()
                if c["steps"] >= c["next_checkpoint"]:
                    while c["next_checkpoint"] <= c["steps"]:
                        c["next_checkpoint"] += cfg.checkpoint_every
                    self.checkpoint()
            bar.close()
            if c["best_objective"] < 0 or c["next_eval"] - cfg.eval_every < c["steps"]:
                self.evaluate()
            self.save_policy(self.out_dir / "final.pt")
            self.checkpoint()
        finally:
            self.logger.close()
        return self.out_dir / "policy.pt"


def train(
    scenario: str,
    cfg: HPPOConfig,
    seed: int,
    out_dir: str | os.PathLike[str],
    resume: bool = True,
    progress: bool = False,
) -> pathlib.Path:
    """Train HPPO on ``scenario``; the best policy's checkpoint path."""
    return HPPORun(scenario, cfg, seed, out_dir).train(resume=resume, progress=progress)
