"""Learners collecting through the native vector env: HPPO ``num_envs`` and the SB3 adapter.

``--hppo``: HPPO training on SA1 with ``num_envs`` 1, 8, 32 (``--hppo-envs``), each a fresh
``HPPORun`` of ``--hppo-steps`` env steps with the default config (n_steps 2048, 10 epochs,
mini-batch 64; evaluation and checkpoints only at the end, as every run's end). Reported:
training env-steps/s (counted steps over the whole ``train()``), collection-only steps/s
(time inside the rollout collection) and the share of stepped env-steps discarded (the
unfinished episodes of the vector path). Sizes alternate for ``--repeats`` rounds; medians.

``--sb3``: at n = 8 and 64 (``--sb3-envs``), ``SB3JointVecEnv`` against SB3's ``DummyVecEnv``
of n ``DiscreteJointActions(JointEnv)``, both on SA1: (a) raw ``step()`` env-steps/s with
masked random actions (masks via ``env_method("action_masks")``, as MaskablePPO fetches
them; action sampling untimed), (b) MaskablePPO's ``collect_rollouts`` (policy forward,
masks, rollout buffer) steps/s. Adapter and DummyVecEnv alternate; medians.

One torch thread. Run: ``python benchmarks/vector_learners.py --hppo --sb3 [--repeats 2]``
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

import numpy as np
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from drone_charger_marl.joint import DiscreteJointActions, JointEnv
from drone_charger_marl.sb3_vec import SB3JointVecEnv


def hppo_once(num_envs: int, steps: int, seed: int = 0) -> dict[str, float]:
    from baselines.hppo.config import HPPOConfig
    from baselines.hppo.train import HPPORun

    cfg = HPPOConfig(total_steps=steps, num_envs=num_envs, eval_every=10**9, checkpoint_every=10**9)
    with tempfile.TemporaryDirectory() as out:
        run = HPPORun("SA1", cfg, seed, out)
        collect_s, stepped = [0.0], [0]
        inner = run._collect if run.venv is None else run._collect_vector
        if run.venv is not None:
            step = run.venv.step

            def counting_step(actions):
                stepped[0] += num_envs
                return step(actions)

            run.venv.step = counting_step

        def timed_collect():
            t = time.perf_counter()
            ro = inner()
            collect_s[0] += time.perf_counter() - t
            return ro

        run._collect = run._collect_vector = timed_collect
        t0 = time.perf_counter()
        run.train()
        total_s = time.perf_counter() - t0
        done = run.counters["steps"]
    discarded = 0.0 if run.venv is None else 1.0 - done / stepped[0]
    return {"steps": done, "train": done / total_s, "collect": done / collect_s[0], "discarded": discarded}


def bench_hppo(sizes: list[int], steps: int, repeats: int) -> None:
    results: dict[int, list[dict[str, float]]] = {b: [] for b in sizes}
    for _ in range(repeats):
        for b in sizes:
            results[b].append(hppo_once(b, steps))
    print(f"\nHPPO on SA1, {steps} env steps a run, medians of {repeats}")
    print("| num_envs | steps | training env-steps/s | collection steps/s | discarded | vs num_envs 1 |")
    print("|---|---|---|---|---|---|")
    base = statistics.median(r["train"] for r in results[sizes[0]])
    for b in sizes:
        rs = results[b]
        train = statistics.median(r["train"] for r in rs)
        collect = statistics.median(r["collect"] for r in rs)
        disc = statistics.median(r["discarded"] for r in rs)
        steps_done = int(statistics.median(r["steps"] for r in rs))
        print(f"| {b} | {steps_done} | {train:,.0f} | {collect:,.0f} | {disc:.1%} | {train / base:.2f}x |")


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
    parser.add_argument("--hppo", action="store_true", help="measure HPPO num_envs")
    parser.add_argument("--sb3", action="store_true", help="measure the SB3 adapter vs DummyVecEnv")
    parser.add_argument("--hppo-envs", nargs="+", type=int, default=[1, 8, 32])
    parser.add_argument("--hppo-steps", type=int, default=8192)
    parser.add_argument("--sb3-envs", nargs="+", type=int, default=[8, 64])
    parser.add_argument("--sb3-steps", type=int, default=16384)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    if not (args.hppo or args.sb3):
        parser.error("choose --hppo and/or --sb3")
    torch.set_num_threads(1)
    if args.hppo:
        bench_hppo(args.hppo_envs, args.hppo_steps, args.repeats)
    if args.sb3:
        bench_sb3(args.sb3_envs, args.sb3_steps, args.repeats)


if __name__ == "__main__":
    main()
