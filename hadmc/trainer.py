"""Training HaDMC (Algorithm 1): initialise, pre-train the decoder, train the latent policy.

Files under ``out_dir``: ``checkpoint.pt`` (the whole run, for ``--resume``), ``policy.pt``
(the best policy on the held-out train deployments; what the leaderboard loads),
``policy_last.pt``, ``metrics.csv`` + ``tb/`` (policy phase), ``pretrain/`` (decoder phase
logs) and ``config.json``.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
from typing import Any

import torch

from baselines.common.checkpoint import load_checkpoint, save_checkpoint
from baselines.common.device import select_device, set_torch_threads
from baselines.common.logger import RunLogger
from baselines.common.loop import LoopConfig, LoopState, OffPolicyLoop, resume_loop, run_payload
from baselines.common.seeding import Generators, make_generators
from drone_charger_marl import constants as C
from drone_charger_marl.errors import CheckpointError, ConfigError
from drone_charger_marl.joint import JointEnv
from hadmc.agent import HaDMCAgent, build_for_scenario
from hadmc.config import HaDMCConfig
from hadmc.policy import save_policy
from hadmc.pretrain import DecoderTrainer, collect_random_transitions

RUN_KIND = "hadmc-run"


@dataclasses.dataclass(frozen=True)
class TrainResult:
    policy_path: pathlib.Path
    """Best policy on the held-out train deployments."""
    state: LoopState
    """Final counters (steps, episodes, updates, best objective)."""


def train_hadmc(
    scenario: str,
    cfg: HaDMCConfig,
    seed: int,
    out_dir: str | pathlib.Path,
    *,
    device: str = "auto",
    resume: bool = False,
    progress: bool = True,
    threads: int = 1,
) -> TrainResult:
    """Train one HaDMC variant on ``scenario``'s train split; resumable from ``out_dir/checkpoint.pt``.

    ``threads``: torch's CPU threads (``set_torch_threads``); the run's numbers do not depend on it."""
    if scenario not in C.SCENARIO_SIZES:
        raise ConfigError(f"scenario ({scenario!r}) must be one of {list(C.SCENARIOS)}.")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed ({seed!r}) must be a non-negative integer.")
    set_torch_threads(threads)
    dev = select_device(device)
    out = pathlib.Path(out_dir)
    ckpt_path = out / "checkpoint.pt"
    saved: dict[str, Any] | None = None
    if ckpt_path.exists():
        if not resume:
            raise ConfigError(
                f"out ({str(out)!r}) already holds a run (checkpoint.pt); pass --resume or another --out."
            )
        saved = load_checkpoint(ckpt_path, (RUN_KIND,))
        _check_same_run(saved, scenario, cfg, seed, ckpt_path)

    # --- one seeding block: every random draw below comes from these generators.
    gens = make_generators(seed)
    setup = build_for_scenario(cfg, scenario, gens, dev)
    agent, env, eval_deps = setup.agent, setup.env, setup.held_out
    ranges, obs_dim = setup.ranges, setup.obs_dim
    # written once the agent is built, so that a config the scenario refuses leaves no run folder
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(
        json.dumps({"scenario": scenario, "seed": seed, "config": cfg.to_dict()}, indent=2)
    )
    replay = agent.new_replay(cfg.buffer_size)
    loop_cfg = LoopConfig(
        total_steps=cfg.total_steps,
        learning_starts=cfg.batch_size,
        eval_every=cfg.eval_every,
        checkpoint_every=cfg.checkpoint_every,
        log_every=min(1000, cfg.eval_every),
        train_freq=cfg.train_freq,
        gradient_steps=cfg.gradient_steps,
        num_envs=cfg.num_envs,
        prior_steps=cfg.collected_before_policy,  # R_pi's env steps count against the budget
    )

    def save_run(loop_state: dict[str, Any]) -> None:
        save_checkpoint(
            ckpt_path, RUN_KIND, run_payload(scenario, seed, cfg, agent, replay, gens, loop_state)
        )

    def save_best(scalars: dict[str, float]) -> None:
        save_policy(
            out / "policy.pt",
            cfg,
            scenario,
            obs_dim,
            ranges,
            agent.td3.actor,
            agent.decoder,
            {"step": loop.state.steps, "seed": seed, **scalars},
        )

    def make_loop(logger: RunLogger) -> OffPolicyLoop:
        return OffPolicyLoop(env, agent, replay, loop_cfg, gens, logger, eval_deps, save_run, save_best, seed)

    if saved is None:
        if cfg.uses_aae:
            _pretrain_decoder(agent, env, cfg, gens, dev, out, seed)
        loop = make_loop(RunLogger(out))
        save_run(loop.state_dict())  # the decoder phase is never redone after this point
    else:
        loop = resume_loop(saved, agent, replay, gens, out, make_loop)
    try:
        state = loop.run(progress=progress) if loop.state.steps < loop_cfg.total_steps else loop.state
    finally:
        loop.logger.close()
    if not (out / "policy.pt").exists():  # every evaluation scored below the initial best of -1 (impossible)
        save_best({"eval/objective": float("nan")})
    save_policy(
        out / "policy_last.pt",
        cfg,
        scenario,
        obs_dim,
        ranges,
        agent.td3.actor,
        agent.decoder,
        {"step": state.steps, "seed": seed},
    )
    return TrainResult(out / "policy.pt", state)


def _pretrain_decoder(
    agent: HaDMCAgent,
    env: JointEnv,
    cfg: HaDMCConfig,
    gens: Generators,
    dev: torch.device,
    out: pathlib.Path,
    seed: int,
) -> None:
    data = collect_random_transitions(env, cfg.pretrain_buffer_size, gens.numpy, seed)
    trainer = DecoderTrainer(agent.decoder, cfg, gens.torch, dev)
    logger = RunLogger(out / "pretrain")
    try:
        trainer.fit(data, cfg.pretrain_steps, gens.numpy, log=logger.log)
    finally:
        logger.close()
    trainer.fix_latent_bounds(data)


def _check_same_run(
    saved: dict[str, Any], scenario: str, cfg: HaDMCConfig, seed: int, path: pathlib.Path
) -> None:
    if saved.get("scenario") != scenario or saved.get("seed") != seed:
        raise CheckpointError(
            f"checkpoint ({str(path)!r}) is for scenario {saved.get('scenario')!r}, seed {saved.get('seed')!r}; "
            f"this run asks for {scenario!r}, seed {seed}."
        )
    theirs, ours = dict(saved.get("config", {})), cfg.to_dict()
    for field in dataclasses.fields(HaDMCConfig):  # runs saved before a field existed had its default
        if field.name not in theirs and field.name in ours:
            theirs[field.name] = field.default
    ours = {k: list(v) if isinstance(v, tuple) else v for k, v in ours.items()}
    theirs = {k: list(v) if isinstance(v, tuple) else v for k, v in theirs.items()}
    diff = sorted(k for k in set(ours) | set(theirs) if ours.get(k) != theirs.get(k))
    if diff:
        raise CheckpointError(
            f"checkpoint ({str(path)!r}) was written with a different config ({', '.join(f'{k}: {theirs.get(k)!r} vs {ours.get(k)!r}' for k in diff)}); "
            "resume with the same budget and variant."
        )
