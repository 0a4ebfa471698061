"""Env-steps/s of the native vector env against Gymnasium's sync vector env and one ParallelEnv.

All three run in the same process on the same scenario with random masked actions drawn
from the env's own ``action_mask`` (uniform over the allowed joint actions, times uniform
over [0, 10]); only ``step()`` is timed (action sampling is not), autoresets included.
The sync env is slow, so it runs fewer steps (``--sync-env-steps`` env-steps per size and
round). Native and sync runs alternate for ``--repeats`` rounds and the medians are
reported, so a change in machine load affects both sides of a ratio alike.
Peak memory of the native env is measured separately with ``tracemalloc`` (construction,
reset and 20 steps), since tracing every allocation would distort the timings.

Goal (issue 7): native >= 50x the sync vector env at B = 4096 on SA4.

Run: ``python benchmarks/vector_throughput.py [--seconds 2] [--scenarios SA1 SA4]
[--sizes 256 1024 4096] [--sync-env-steps 20000] [--repeats 3] [--collection]``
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


def time_sb3_dummy_vec_env(scenario: str, num_envs: int, env_steps: int, seed: int = 0) -> float:
    """Env-steps/s of SB3's ``DummyVecEnv`` over ``JointEnv`` (what SB3 learners step today)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from drone_charger_marl.joint import JointEnv

    env = DummyVecEnv([lambda: JointEnv(scenario=scenario) for _ in range(num_envs)])
    env.seed(seed)
    env.reset()
    rng = np.random.default_rng(seed)
    time_high = float(env.action_space[1].high[0])
    elapsed, done = 0.0, 0
    while done < env_steps:
        mask = np.stack(env.env_method("action_masks")).astype(np.int8)
        a_dis, times = masked_joint_actions(rng, mask, time_high)
        actions = list(zip(a_dis.tolist(), times, strict=True))
        t0 = time.perf_counter()
        env.step(actions)
        elapsed += time.perf_counter() - t0
        done += num_envs
    return done / elapsed


def td3_update_ms(obs_size: int, batch: int = 256, hidden: int = 256, updates: int = 50) -> float:
    """Milliseconds of one TD3-sized gradient step (twin critic + actor, Adam), one CPU thread.

    A self-contained stand-in for the learners' update (two hidden layers of ``hidden``),
    to say how much of a one-update-per-stage loop the environment is.
    """
    import torch
    from torch import nn

    def mlp(n_in: int, n_out: int) -> nn.Module:
        return nn.Sequential(
            nn.Linear(n_in, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, n_out)
        )

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one learner process per core; more threads only contend here
    gen = torch.Generator().manual_seed(0)
    actor, q1, q2 = mlp(obs_size, 2), mlp(obs_size + 2, 1), mlp(obs_size + 2, 1)
    opt_a = torch.optim.Adam(actor.parameters(), lr=1e-3)
    opt_c = torch.optim.Adam([*q1.parameters(), *q2.parameters()], lr=1e-3)
    obs = torch.rand((batch, obs_size), generator=gen)
    act = torch.rand((batch, 2), generator=gen)
    target = torch.rand((batch, 1), generator=gen)

    def step() -> None:
        x = torch.cat([obs, act], dim=1)
        loss = ((q1(x) - target) ** 2).mean() + ((q2(x) - target) ** 2).mean()
        opt_c.zero_grad()
        loss.backward()
        opt_c.step()
        actor_loss = -q1(torch.cat([obs, actor(obs)], dim=1)).mean()
        opt_a.zero_grad()
        actor_loss.backward()
        opt_a.step()

    for _ in range(5):
        step()
    t0 = time.perf_counter()
    for _ in range(updates):
        step()
    elapsed = time.perf_counter() - t0
    torch.set_num_threads(threads)
    return elapsed / updates * 1e3


def collection_report(scenarios: list[str], sizes: list[int], seconds: float) -> None:
    """Item 3 of issue 7: how much the native env could speed up experience collection."""
    print("\nexperience collection (issue 7, item 3):")
    for scenario in scenarios:
        single = time_parallel_env(scenario, 5000)
        env = JointVectorEnv(num_envs=1, scenario=scenario)
        update = td3_update_ms(env.single_observation_space.shape[0])
        stage_ms = 1e3 / single
        print(
            f"  {scenario}: one ParallelEnv stage {1e3 * stage_ms:.1f} us; one TD3-sized update (batch 256, "
            f"2x256) {update:.2f} ms: at one update per stage the env is "
            f"{100 * stage_ms / (stage_ms + update):.1f}% of the loop"
        )
        for b in sizes:
            native_env = gym.make_vec(
                dcm.JOINT_ID, num_envs=b, vectorization_mode="vector_entry_point", scenario=scenario
            )
            native = time_vector_env(native_env, 20 * b, seconds)
            dummy = time_sb3_dummy_vec_env(scenario, b, max(5 * b, 5000))
            print(
                f"  {scenario} B={b:5d}: SB3 DummyVecEnv {dummy:9.0f} env-steps/s, native {native:10.0f} "
                f"({native / dummy:.1f}x)"
            )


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
    parser.add_argument("--repeats", type=int, default=3, help="interleaved rounds; medians reported")
    parser.add_argument(
        "--collection", action="store_true", help="also: SB3 DummyVecEnv and TD3-update cost (item 3)"
    )
    parser.add_argument("--collection-sizes", nargs="+", type=int, default=[16, 256])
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
            sync_env = gym.make_vec(dcm.JOINT_ID, num_envs=b, vectorization_mode="sync", scenario=scenario)
            natives, syncs = [], []
            for rep in range(args.repeats):  # interleaved, so a load change hits both sides
                natives.append(time_vector_env(native_env, 20 * b, args.seconds / args.repeats, seed=rep))
                syncs.append(time_vector_env(sync_env, args.sync_env_steps, 0.0, seed=rep))
            native, sync = float(np.median(natives)), float(np.median(syncs))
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
    if args.collection:
        collection_report(args.scenarios, args.collection_sizes, args.seconds)


if __name__ == "__main__":
    main()
