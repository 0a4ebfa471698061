"""SB3 learners collecting through the native vector env: the ``SB3JointVecEnv`` adapter.

(The PPO core's HPPO and PPO-Mask collect from ``JointVectorEnv`` themselves; their training
throughput against MaskablePPO is ``benchmarks/learner_throughput.py``.)

``--sb3``: at n = 8 and 64 (``--sb3-envs``), ``SB3JointVecEnv`` against SB3's ``DummyVecEnv``
of n ``DiscreteJointActions(JointEnv)``, both on SA1: (a) raw ``step()`` env-steps/s with
masked random actions (masks via ``env_method("action_masks")``, as MaskablePPO fetches
them; action sampling untimed), (b) MaskablePPO's ``collect_rollouts`` (policy forward,
masks, rollout buffer) steps/s. Adapter and DummyVecEnv alternate; medians.

One torch thread. Run: ``python benchmarks/vector_learners.py [--repeats 2]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from drone_charger_marl.joint import DiscreteJointActions, JointEnv
from drone_charger_marl.sb3_vec import SB3JointVecEnv


def _step_rate(env, n: int, env_steps: int, rng: np.random.Generator) -> float:
    env.seed(0)
    env.reset()
    iters = max(env_steps // n, 1)
    elapsed = 0.0
    for _ in range(iters):
        masks = np.stack(env.env_method("action_masks"))
        scores = rng.random(masks.shape) - 2.0 * ~masks
        actions = scores.argmax(axis=1)
        t = time.perf_counter()
        env.step(actions)
        elapsed += time.perf_counter() - t
    return iters * n / elapsed


def _collect_rate(env, n: int, env_steps: int) -> float:
    from sb3_contrib import MaskablePPO

    n_steps = max(env_steps // n, 2)
    model = MaskablePPO("MlpPolicy", env, n_steps=n_steps, batch_size=64, seed=0, device="cpu")
    _, callback = model._setup_learn(n_steps * n, None)
    callback.on_training_start(locals(), globals())
    t = time.perf_counter()
    model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=n_steps)
    return n_steps * n / (time.perf_counter() - t)


def bench_sb3(sizes: list[int], env_steps: int, repeats: int) -> None:
    rng = np.random.default_rng(0)
    out: dict[tuple[str, int, str], list[float]] = {}
    for _ in range(repeats):
        for n in sizes:
            makers = {
                "adapter": lambda n=n: SB3JointVecEnv(n, scenario="SA1"),
                "dummy": lambda n=n: DummyVecEnv(
                    [lambda: DiscreteJointActions(JointEnv(scenario="SA1")) for _ in range(n)]
                ),
            }
            for name, make in makers.items():
                out.setdefault((name, n, "step"), []).append(_step_rate(make(), n, env_steps, rng))
                out.setdefault((name, n, "collect"), []).append(_collect_rate(make(), n, env_steps))
    print(f"\nSB3 on SA1 (DiscreteJointActions), {env_steps} env steps a measurement, medians of {repeats}")
    print(
        "| n | DummyVecEnv step() | adapter step() | ratio | DummyVecEnv PPO-Mask collect | adapter collect | ratio |"
    )
    print("|---|---|---|---|---|---|---|")
    for n in sizes:
        med = {k: statistics.median(v) for k, v in out.items() if k[1] == n}
        ds, as_ = med[("dummy", n, "step")], med[("adapter", n, "step")]
        dc, ac = med[("dummy", n, "collect")], med[("adapter", n, "collect")]
        print(f"| {n} | {ds:,.0f} | {as_:,.0f} | {as_ / ds:.1f}x | {dc:,.0f} | {ac:,.0f} | {ac / dc:.1f}x |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--sb3", action="store_true", help="accepted for compatibility (the only measurement)"
    )
    parser.add_argument("--sb3-envs", nargs="+", type=int, default=[8, 64])
    parser.add_argument("--sb3-steps", type=int, default=16384)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(1)
    bench_sb3(args.sb3_envs, args.sb3_steps, args.repeats)


if __name__ == "__main__":
    main()
