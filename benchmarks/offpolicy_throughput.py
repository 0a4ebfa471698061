"""Training env-steps/s of the off-policy learners at the paper's setting and at the ``1M`` budget's.

    python benchmarks/offpolicy_throughput.py [--scenario SA1] [--learners HaDMC,TD3,HyAR]

For each learner (HaDMC, SB3's TD3, HyAR) and each setting, side by side in one run:

- ``paper``: the ``paper`` budget's config: one env, one update after every env step;
- ``1M``: the ``1M`` budget's config: ``num_envs`` envs and its update-to-data ratio.

It times the learner's real training loop (HaDMC and HyAR: ``OffPolicyLoop``; TD3: SB3's
``learn`` on the budget's env), collection and updates together, wall clock and process CPU time,
from a replay that already holds ``learning_starts`` rows (so updates run from the first step; HyAR's
representation is pre-trained first, so it acts with its actor). Then, apart: seconds per update,
one held-out evaluation, and the phases before policy training (HaDMC: R_pi's random collection and
the decoder's pre-training steps). The projection for the setting's budget (8,000,000 env steps at
``paper``, 1,000,000 at ``1M``) is budget / env-steps/s + the phases before + the evaluations. One
torch thread; measurements are medians over ``--repeats``.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from collections.abc import Callable
from typing import Any

import torch

SETTINGS = {"paper": 8_000_000, "1M": 1_000_000}
"""Setting (a leaderboard budget's config) -> the env steps its projection is for."""


@dataclasses.dataclass
class Timing:
    """What one (learner, setting) measured."""

    num_envs: int
    updates_per_step: float
    steps: int
    wall: float
    cpu: float
    per_update: float
    per_eval: float
    evals: int
    before: float
    """Seconds of the phases before policy training at the setting's budget (projected)."""

    def projected(self, budget: int) -> float:
        return budget / (self.steps / self.wall) + self.before + self.evals * self.per_eval


def _clock(fn: Callable[[], Any]) -> tuple[float, float]:
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def _timing(
    cfg: Any,
    setting: str,
    steps: int,
    clocks: tuple[float, float],
    per_update: float,
    per_eval: float,
    before: float,
) -> Timing:
    """A ``Timing`` whose collection settings (envs, updates per env step, evaluations) come from ``cfg``."""
    return Timing(
        cfg.num_envs, cfg.gradient_steps / (cfg.train_freq * cfg.num_envs), steps, *clocks, per_update, per_eval,
        SETTINGS[setting] // cfg.eval_every, before,
    )  # fmt: skip


def _loop_run(
    env, agent, replay, cfg, gens, num_envs: int, steps: int, learning_starts: int
) -> tuple[float, float]:  # noqa: ANN001
    """(wall, cpu) of ``OffPolicyLoop.run`` for ``steps`` env steps, evaluations left out."""
    from baselines.common.logger import RunLogger
    from baselines.common.loop import LoopConfig, OffPolicyLoop

    never = 100 * steps
    loop_cfg = LoopConfig(
        total_steps=steps,
        learning_starts=learning_starts,
        eval_every=never,
        checkpoint_every=never,
        train_freq=cfg.train_freq,
        gradient_steps=cfg.gradient_steps,
        num_envs=num_envs,
    )
    with tempfile.TemporaryDirectory() as tmp:
        logger = RunLogger(tmp)
        loop = OffPolicyLoop(
            env, agent, replay, loop_cfg, gens, logger, [], lambda s: None, lambda s: None, 0
        )
        loop.evaluate = lambda: {"eval/objective": 0.0}  # type: ignore[method-assign]
        try:
            return _clock(lambda: loop.run(progress=False))
        finally:
            logger.close()


def hadmc(scenario: str, setting: str, steps: int, updates: int) -> Timing:
    from baselines.common.evaluation import evaluate_objective
    from baselines.common.seeding import make_generators
    from hadmc.agent import build_for_scenario, exploring_transitions
    from hadmc.config import budget_config
    from hadmc.pretrain import DecoderTrainer, collect_random_transitions

    cfg = budget_config(setting, SETTINGS[setting])
    gens = make_generators(0)
    setup = build_for_scenario(cfg, scenario, gens, torch.device("cpu"))
    agent, env = setup.agent, setup.env
    replay = agent.new_replay(cfg.buffer_size)
    for t in exploring_transitions(agent, env, cfg.batch_size):
        replay.add(*t)
    wall, cpu = _loop_run(env, agent, replay, cfg, gens, cfg.num_envs, steps, cfg.batch_size)
    per_update = _clock(lambda: [agent.update(replay) for _ in range(updates)])[0] / updates
    per_eval = _clock(lambda: evaluate_objective(agent.greedy, setup.held_out))[0]
    rows = 2_000
    collect = _clock(lambda: collect_random_transitions(env, rows, gens.numpy, 0))[0] / rows
    data = collect_random_transitions(env, rows, gens.numpy, 0)
    trainer = DecoderTrainer(agent.decoder, cfg, gens.torch, torch.device("cpu"))
    fit = max(5, updates // 4)
    per_decoder_step = _clock(lambda: trainer.fit(data, fit, gens.numpy))[0] / fit
    before = cfg.pretrain_buffer_size * collect + cfg.pretrain_steps * per_decoder_step
    print(
        f"  HaDMC {setting}: R_pi {collect * 1e6:.0f} us/env step, decoder {per_decoder_step * 1e3:.1f} ms/step "
        f"(batch {cfg.pretrain_batch_size}): {cfg.pretrain_buffer_size:,} rows + {cfg.pretrain_steps:,} steps "
        f"= {before:.0f} s before policy training",
        flush=True,
    )
    return _timing(cfg, setting, steps, (wall, cpu), per_update, per_eval, before)


def hyar(scenario: str, setting: str, steps: int, updates: int) -> Timing:
    from baselines.common.evaluation import evaluate_objective
    from baselines.common.replay import ReplayBuffer
    from baselines.common.seeding import make_generators
    from baselines.common.splits import train_eval_split
    from baselines.common.time_map import TimeMap
    from baselines.hyar.agent import HyARAgent
    from baselines.hyar.config import budget_config
    from drone_charger_marl.joint import JointEnv

    cfg = budget_config(setting, SETTINGS[setting])
    gens = make_generators(0)
    train, held_out = train_eval_split(scenario, cfg.eval_deployments)
    env = JointEnv(deployments=train, reward=cfg.reward)
    obs_dim = int(env.observation_space.shape[0])
    agent = HyARAgent(cfg, obs_dim, TimeMap.from_params(env.m, train[0].params), gens, torch.device("cpu"))
    replay = ReplayBuffer(cfg.buffer_size, obs_dim, agent.store_dim)
    obs, info = env.reset(seed=0)
    for _ in range(max(cfg.batch_size, 1_000)):  # warm-up rows, then a short representation phase
        action, stored = agent.explore(obs, info["action_mask"])
        nxt, reward, term, trunc, info = env.step(action)
        replay.add(obs, stored, reward, nxt, term)
        obs = nxt
        if term or trunc:
            obs, info = env.reset()
    vae_steps = 50
    per_vae_step = _clock(lambda: agent.train_representation(replay, vae_steps))[0] / vae_steps
    agent.pretrained = True
    wall, cpu = _loop_run(env, agent, replay, cfg, gens, cfg.num_envs, steps, cfg.batch_size)
    per_update = _clock(lambda: [agent.update(replay) for _ in range(updates)])[0] / updates
    per_eval = _clock(lambda: evaluate_objective(agent.greedy, held_out))[0]
    # its warm-up collection is in the budget's env steps; only the representation phase comes before
    return _timing(cfg, setting, steps, (wall, cpu), per_update, per_eval, cfg.pretrain_steps * per_vae_step)


def td3(scenario: str, setting: str, steps: int, updates: int) -> Timing:
    from baselines import sb3_agents
    from baselines.common.evaluation import evaluate_objective
    from baselines.common.splits import train_eval_split
    from drone_charger_marl.joint import JointEnv

    cfg = sb3_agents.budget_config("TD3", setting, SETTINGS[setting])
    n = cfg.num_envs
    warm = -(-cfg.batch_size // n) * n
    cfg = dataclasses.replace(cfg, learning_starts=warm)
    train, held_out = train_eval_split(scenario, cfg.eval_deployments)
    model = sb3_agents.build_model("TD3", cfg, sb3_agents.make_train_env("TD3", cfg, train), 0)
    model.learn(warm)  # random steps into the replay; learning starts after them
    steps = -(-steps // n) * n
    wall, cpu = _clock(lambda: model.learn(steps, reset_num_timesteps=False))
    per_update = _clock(lambda: model.train(gradient_steps=updates, batch_size=cfg.batch_size))[0] / updates
    adapter = sb3_agents.make_adapter("TD3", JointEnv(deployments=held_out))
    act = sb3_agents.joint_act("TD3", model, adapter)
    per_eval = _clock(lambda: evaluate_objective(act, held_out))[0]
    return _timing(cfg, setting, steps, (wall, cpu), per_update, per_eval, 0.0)


LEARNERS = {"HaDMC": hadmc, "TD3": td3, "HyAR": hyar}
STEPS = {"paper": 500, "1M": 6_000}
"""Default env steps timed per setting (the paper's setting does one update per step)."""


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.1f} h" if seconds >= 3600 else f"{seconds / 60:.0f} min"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="SA1")
    p.add_argument("--learners", default=",".join(LEARNERS))
    p.add_argument("--paper-steps", type=int, default=STEPS["paper"], help="env steps timed at 'paper'")
    p.add_argument(
        "--1m-steps", dest="m_steps", type=int, default=STEPS["1M"], help="env steps timed at '1M'"
    )
    p.add_argument("--updates", type=int, default=100, help="updates timed apart for s/update")
    p.add_argument("--repeats", type=int, default=2, help="settings alternate this many times; medians")
    args = p.parse_args()
    torch.set_num_threads(1)
    names = [n.strip() for n in args.learners.split(",") if n.strip()]
    unknown = [n for n in names if n not in LEARNERS]
    if unknown:
        raise SystemExit(f"--learners: {unknown} not among {list(LEARNERS)}")
    steps = {"paper": args.paper_steps, "1M": args.m_steps}
    results: dict[tuple[str, str], list[Timing]] = {}
    for _ in range(args.repeats):
        for name in names:
            for setting in SETTINGS:
                print(f"timing {name} at {setting} ({steps[setting]} env steps) ...", flush=True)
                results.setdefault((name, setting), []).append(
                    LEARNERS[name](args.scenario, setting, steps[setting], args.updates)
                )
    print(f"\nscenario {args.scenario}, one torch thread, medians of {args.repeats}")
    head = (
        f"{'learner':7} {'setting':7} {'envs':>4} {'upd/step':>8} {'env-steps/s':>11} {'(cpu)':>8} "
        f"{'s/update':>9} {'s/eval':>7} {'before':>8}  projected wall"
    )
    print(head)
    print("-" * len(head))
    for (name, setting), runs in results.items():

        def med(f: Callable[[Timing], float], runs: list[Timing] = runs) -> float:
            return statistics.median(f(r) for r in runs)

        t = runs[0]
        rate, cpu_rate = med(lambda r: r.steps / r.wall), med(lambda r: r.steps / r.cpu)
        budget = SETTINGS[setting]
        wall = statistics.median(r.projected(budget) for r in runs)
        updates_wall = budget * t.updates_per_step * med(lambda r: r.per_update)
        print(
            f"{name:7} {setting:7} {t.num_envs:>4} {t.updates_per_step:>8.4g} {rate:>11.1f} {cpu_rate:>8.1f} "
            f"{med(lambda r: r.per_update):>9.4f} {med(lambda r: r.per_eval):>7.2f} {med(lambda r: r.before):>7.0f}s"
            f"  {budget:,} steps: {_hours(wall)} (updates alone {_hours(updates_wall)})"
        )


if __name__ == "__main__":
    main()
