"""A HyAR training run on the shared off-policy loop (``baselines.common.loop``).

Files in ``out_dir`` as for HaDMC: ``checkpoint.pt`` (the whole run: agent, replay, generators,
loop counters and the env's deployment RNG, taken between episodes; with ``num_envs`` > 1 the
vector env's whole state, taken between its steps), ``policy.pt`` (best on
the held-out train deployments; what ``train`` returns), ``policy_last.pt``, ``metrics.csv`` +
``tb/``. A resumed run repeats the uninterrupted one exactly on CPU.
"""

from __future__ import annotations

import os
import pathlib
from typing import Any

import torch

from baselines.common.checkpoint import load_checkpoint, save_checkpoint
from baselines.common.device import select_device
from baselines.common.logger import RunLogger
from baselines.common.loop import LoopConfig, OffPolicyLoop, resume_loop, run_payload
from baselines.common.replay import ReplayBuffer
from baselines.common.seeding import make_generators
from baselines.common.splits import train_eval_split
from baselines.common.time_map import TimeMap
from baselines.hyar.agent import HyARAgent
from baselines.hyar.config import HyARConfig
from drone_charger_marl.errors import CheckpointError, ConfigError
from drone_charger_marl.joint import JointEnv
from drone_charger_marl.standard_set import check_scenario

RUN_KIND = "hyar-run"
POLICY_KIND = "hyar-policy"
VAE_TRAINING_ONLY = ("encoder.", "dyn_head.")
"""Representation weights acting never reads (``greedy``: the table, the decoder and its u-head);
left out of policy files."""


def save_policy(
    path: pathlib.Path, agent: HyARAgent, cfg: HyARConfig, scenario: str, obs_dim: int, extra: dict[str, Any]
) -> None:
    save_checkpoint(
        path,
        POLICY_KIND,
        {
            "scenario": scenario,
            "config": cfg.to_dict(),
            "obs_dim": obs_dim,
            "m": agent.times.m,
            "actor": agent.td3.actor.state_dict(),
            "vae": {k: v for k, v in agent.vae.state_dict().items() if not k.startswith(VAE_TRAINING_ONLY)},
            "low": agent.low.clone(),
            "high": agent.high.clone(),
            **extra,
        },
    )


def train(
    scenario: str,
    cfg: HyARConfig,
    seed: int,
    out_dir: str | os.PathLike[str],
    *,
    device: str = "auto",
    resume: bool = False,
    progress: bool = False,
) -> pathlib.Path:
    """Train HyAR on ``scenario``'s train split; the best policy's path. Resumable from ``checkpoint.pt``."""
    scenario = check_scenario(scenario)
    if not isinstance(cfg, HyARConfig):
        raise ConfigError(f"cfg ({type(cfg).__name__}) must be a HyARConfig.")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed ({seed!r}) must be a non-negative integer.")
    dev = select_device(
        "cpu" if device == "auto" else device
    )  # per-step acting: small MLPs are fastest on CPU
    out = pathlib.Path(out_dir)
    ckpt = out / "checkpoint.pt"
    saved = None
    if ckpt.exists():
        if not resume:
            raise ConfigError(
                f"out ({str(out)!r}) already holds a run (checkpoint.pt); pass --resume or another --out."
            )
        saved = load_checkpoint(ckpt, (RUN_KIND,))
        theirs = {
            k: v for k, v in HyARConfig.from_dict(saved["config"]).to_dict().items() if k != "total_steps"
        }
        ours = {k: v for k, v in cfg.to_dict().items() if k != "total_steps"}
        if saved["scenario"] != scenario or saved["seed"] != seed or theirs != ours:
            raise CheckpointError(
                f"checkpoint ({str(ckpt)!r}) is {saved['scenario']}, seed {saved['seed']}, config {theirs}; this run "
                f"is {scenario}, seed {seed}, config {ours}."
            )
    out.mkdir(parents=True, exist_ok=True)

    gens = make_generators(seed)
    train_deps, eval_deps = train_eval_split(scenario, cfg.eval_deployments)
    env = JointEnv(deployments=train_deps, reward=cfg.reward)
    obs_dim = int(env.observation_space.shape[0])
    agent = HyARAgent(cfg, obs_dim, TimeMap.from_params(env.m, train_deps[0].params), gens, dev)
    replay = ReplayBuffer(cfg.buffer_size, obs_dim, agent.store_dim)
    loop_cfg = LoopConfig(
        total_steps=cfg.total_steps,
        learning_starts=cfg.warmup_steps,
        eval_every=cfg.eval_every,
        checkpoint_every=cfg.checkpoint_every,
        log_every=min(1000, cfg.eval_every),
        train_freq=cfg.train_freq,
        gradient_steps=cfg.gradient_steps,
        num_envs=cfg.num_envs,
    )

    def save_run(loop_state: dict[str, Any]) -> None:
        save_checkpoint(ckpt, RUN_KIND, run_payload(scenario, seed, cfg, agent, replay, gens, loop_state))

    def save_best(scalars: dict[str, float]) -> None:
        save_policy(out / "policy.pt", agent, cfg, scenario, obs_dim, {"step": loop.state.steps, **scalars})

    def make_loop(logger: RunLogger) -> OffPolicyLoop:
        return OffPolicyLoop(env, agent, replay, loop_cfg, gens, logger, eval_deps, save_run, save_best, seed)

    if saved is None:
        loop = make_loop(RunLogger(out))
    else:
        loop = resume_loop(saved, agent, replay, gens, out, make_loop)
    try:
        state = loop.run(progress=progress) if loop.state.steps < cfg.total_steps else loop.state
    finally:
        loop.logger.close()
    save_policy(out / "policy_last.pt", agent, cfg, scenario, obs_dim, {"step": state.steps})
    return out / "policy.pt"


def load_policy_state(path: str | os.PathLike[str]) -> dict[str, Any]:
    return load_checkpoint(path, (POLICY_KIND,), map_location=torch.device("cpu"))
