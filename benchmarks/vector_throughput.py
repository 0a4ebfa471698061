"""Env-steps/s of the native vector env against Gymnasium's sync vector env and one ParallelEnv.

All three run in the same process on the same scenario with random masked actions drawn
from the env's own ``action_mask`` (uniform over the allowed joint actions, times uniform
over [0, 10]); only ``step()`` is timed (action sampling is not), autoresets included.
The sync env is slow, so it runs fewer steps (``--sync-env-steps`` env-steps per size).
Peak memory of the native env is measured separately with ``tracemalloc`` (construction,
reset and 20 steps), since tracing every allocation would distort the timings.

Goal (issue 7): native >= 50x the sync vector env at B = 4096 on SA4.

Run: ``python benchmarks/vector_throughput.py [--seconds 2] [--scenarios SA1 SA4]
[--sizes 256 1024 4096] [--sync-env-steps 20000]``
"""

from __future__ import annotations

import argparse
import resource
import time
import tracemalloc

import gymnasium as gym
import numpy as np

import drone_charger_marl as dcm
from drone_charger_marl.env import CHARGER, DRONE
from drone_charger_marl.vector import JointVectorEnv

GOAL_SCENARIO, GOAL_SIZE, GOAL_RATIO = "SA4", 4096, 50.0


def masked_joint_actions(
    rng: np.random.Generator, mask: np.ndarray, time_high: float
) -> tuple[np.ndarray, np.ndarray]:
    """Uniform over allowed joint actions (any action where none is allowed)."""
    scores = rng.random(mask.shape)
    scores[mask == 0] -= 2.0
    times = rng.uniform(0.0, time_high, size=(mask.shape[0], 1)).astype(np.float32)
    return scores.argmax(axis=1), times


def time_vector_env(env: gym.vector.VectorEnv, env_steps: int, seconds: float, seed: int = 0) -> float:
    """Env-steps/s of ``env.step`` over at least ``env_steps`` env-steps and ``seconds``."""
    rng = np.random.default_rng(seed)
    _, info = env.reset(seed=seed)
    time_high = float(env.single_action_space[1].high[0])
    for _ in range(3):  # warm-up
        _, _, _, _, info = env.step(masked_joint_actions(rng, info["action_mask"], time_high))
    elapsed, done = 0.0, 0
    while done < env_steps or elapsed < seconds:
        actions = masked_joint_actions(rng, info["action_mask"], time_high)
        t0 = time.perf_counter()
        _, _, _, _, info = env.step(actions)
        elapsed += time.perf_counter() - t0
        done += env.num_envs
    return done / elapsed


def time_parallel_env(scenario: str, env_steps: int, seed: int = 0) -> float:
    """Stage-steps/s of one ``DroneChargerParallelEnv`` (resets not timed)."""
    env = dcm.parallel_env(scenario=scenario, split="train")
    rng = np.random.default_rng(seed)
    _, infos = env.reset(seed=seed)
    elapsed = 0.0
    for _ in range(env_steps):
        if not env.agents:
            _, infos = env.reset()
        dmask, cmask = infos[DRONE]["action_mask"], infos[CHARGER]["action_mask"]
        a = int(rng.choice(np.flatnonzero(dmask))) if dmask.any() else 1
        ck = int(rng.choice(np.flatnonzero(cmask))) if cmask.any() else 0
        actions = {
            DRONE: (a, np.array([rng.uniform(0.0, 10.0)], np.float32)),
            CHARGER: (ck, np.array([rng.uniform(0.0, 10.0)], np.float32)),
        }
        t0 = time.perf_counter()
        _, _, _, _, infos = env.step(actions)
        elapsed += time.perf_counter() - t0
    return env_steps / elapsed


def peak_memory_mib(scenario: str, num_envs: int) -> float:
    """Peak traced allocation (MiB) of building, resetting and stepping the native env."""
    rng = np.random.default_rng(0)
    tracemalloc.start()
    env = JointVectorEnv(num_envs=num_envs, scenario=scenario)
    _, info = env.reset(seed=0)
    for _ in range(20):
        _, _, _, _, info = env.step(masked_joint_actions(rng, info["action_mask"], env.time_high))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="minimum timed seconds, native env")
    parser.add_argument("--scenarios", nargs="+", default=["SA1", "SA4"])
    parser.add_argument("--sizes", nargs="+", type=int, default=[256, 1024, 4096])
    parser.add_argument("--sync-env-steps", type=int, default=20_000, help="env-steps per sync run")
    parser.add_argument("--single-steps", type=int, default=20_000, help="steps of the single env")
    args = parser.parse_args()
    print(
        f"{'scenario':8} {'B':>5} {'native/s':>11} {'sync/s':>9} {'single/s':>9} "
        f"{'x sync':>7} {'x single':>8} {'peak MiB':>8}"
    )
    goal_ratio = None
    for scenario in args.scenarios:
        single = time_parallel_env(scenario, args.single_steps)
        for b in args.sizes:
            native_env = gym.make_vec(
                dcm.JOINT_ID, num_envs=b, vectorization_mode="vector_entry_point", scenario=scenario
            )
            native = time_vector_env(native_env, 20 * b, args.seconds)
            sync_env = gym.make_vec(dcm.JOINT_ID, num_envs=b, vectorization_mode="sync", scenario=scenario)
            sync = time_vector_env(sync_env, args.sync_env_steps, 0.0)
            sync_env.close()
            peak = peak_memory_mib(scenario, b)
            ratio = native / sync
            if scenario == GOAL_SCENARIO and b == GOAL_SIZE:
                goal_ratio = ratio
            print(
                f"{scenario:8} {b:5d} {native:11.0f} {sync:9.0f} {single:9.0f} "
                f"{ratio:6.1f}x {native / single:7.1f}x {peak:8.1f}"
            )
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"process peak RSS: {rss:.0f} MiB (all runs, sync envs included)")
    if goal_ratio is not None:
        verdict = "met" if goal_ratio >= GOAL_RATIO else "NOT met"
        print(
            f"goal: native >= {GOAL_RATIO:.0f}x sync at B={GOAL_SIZE} on {GOAL_SCENARIO}: "
            f"{goal_ratio:.1f}x ({verdict})"
        )


if __name__ == "__main__":
    main()
