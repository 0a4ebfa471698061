"""Training env-steps/s of HaDMC against SB3's TD3 on the joint Box adapter, same run, same sizes.

Both learners use actor and critics of hidden widths ``--hidden`` (default 256,256), batch
256, replay 1e4, one gradient step per env step from step 256 on, actor every 30 critic
steps, one torch thread, CPU. HaDMC runs its real training loop (``OffPolicyLoop``, with
decoding, masks and CSV/TensorBoard logging; decoder pre-training and evaluation are left
out, they are not per-step costs); SB3 runs ``TD3.learn`` on
``drone_charger_marl.joint.make_joint_box``. The two alternate ``--repeats`` times and the
median of each is compared. Goal: ratio >= 1.0.

Run: ``python benchmarks/training_throughput.py [--scenario SA1] [--steps 3000] [--repeats 2]``
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

import numpy as np
import torch


def hadmc_steps_per_second(scenario: str, steps: int, hidden: tuple[int, ...], seed: int = 0) -> float:
    from baselines.common.logger import RunLogger
    from baselines.common.loop import LoopConfig, OffPolicyLoop
    from baselines.common.seeding import make_generators
    from baselines.common.time_map import TimeMap
    from drone_charger_marl.joint import JointEnv
    from drone_charger_marl.standard_set import load_deployments
    from hadmc.agent import HaDMCAgent
    from hadmc.config import HaDMCConfig

    cfg = HaDMCConfig(hidden=hidden, total_steps=steps)
    deps = load_deployments(scenario, "train")
    env = JointEnv(deployments=deps)
    obs_dim = int(env.observation_space.shape[0])
    gens = make_generators(seed)
    agent = HaDMCAgent(cfg, obs_dim, TimeMap.from_params(env.m, deps[0].params), gens, torch.device("cpu"))
    replay = agent.new_replay(cfg.buffer_size)
    never = 10 * steps
    loop_cfg = LoopConfig(
        total_steps=steps, learning_starts=cfg.batch_size, eval_every=never, checkpoint_every=never
    )
    with tempfile.TemporaryDirectory() as tmp:
        logger = RunLogger(tmp)
        loop = OffPolicyLoop(
            env, agent, replay, loop_cfg, gens, logger, deps[:1], lambda s: None, lambda s: None, seed
        )
        t = time.perf_counter()
        _run_without_final_eval(loop)
        elapsed = time.perf_counter() - t
        logger.close()
    return steps / elapsed


def _run_without_final_eval(loop) -> None:  # type: ignore[no-untyped-def]
    """``loop.run`` evaluates and checkpoints once at the end; neither is a per-step cost."""
    loop.evaluate = lambda: {"eval/objective": 0.0}  # type: ignore[method-assign]
    loop.run(progress=False)


def sb3_steps_per_second(scenario: str, steps: int, hidden: tuple[int, ...], seed: int = 0) -> float:
    from stable_baselines3 import TD3
    from stable_baselines3.common.noise import NormalActionNoise

    from drone_charger_marl.joint import make_joint_box

    env = make_joint_box(scenario=scenario, split="train")
    model = TD3(
        "MlpPolicy",
        env,
        learning_rate=4e-5,
        buffer_size=10_000,
        learning_starts=256,
        batch_size=256,
        tau=5e-3,
        gamma=0.995,
        train_freq=1,
        gradient_steps=1,
        policy_delay=30,
        target_policy_noise=0.4,
        target_noise_clip=0.5,
        action_noise=NormalActionNoise(np.zeros(2), np.full(2, 0.1)),
        policy_kwargs={"net_arch": list(hidden)},
        seed=seed,
        device="cpu",
        verbose=0,
    )
    t = time.perf_counter()
    model.learn(total_timesteps=steps)
    return steps / (time.perf_counter() - t)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="SA1")
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--hidden", default="256,256")
    args = parser.parse_args()
    torch.set_num_threads(1)
    hidden = tuple(int(w) for w in args.hidden.split(","))
    ours, theirs = [], []
    for _ in range(args.repeats):
        ours.append(hadmc_steps_per_second(args.scenario, args.steps, hidden))
        theirs.append(sb3_steps_per_second(args.scenario, args.steps, hidden))
    h, s = statistics.median(ours), statistics.median(theirs)
    print(
        f"scenario {args.scenario}, {args.steps} env steps x {args.repeats}, hidden {hidden}, 1 torch thread"
    )
    print(f"HaDMC   {h:8.1f} env-steps/s  (runs: {', '.join(f'{v:.1f}' for v in ours)})")
    print(f"SB3 TD3 {s:8.1f} env-steps/s  (runs: {', '.join(f'{v:.1f}' for v in theirs)})")
    print(f"ratio HaDMC / SB3 TD3: {h / s:.2f}x (goal >= 1.0x)")


if __name__ == "__main__":
    main()
