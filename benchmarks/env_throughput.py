"""Stage-steps/s of the ParallelEnv against MPE's ``simple_spread`` (mpe2's newest ``simple_spread_vN``).

Both envs are stepped with valid, presampled actions (ours: masked samples taken from a
replayed trajectory, so each action is valid where it is used) for the same wall time in
the same run; resets are included. Prints steps/s and the ratio. Goal: >= 15x MPE.

Run: ``python benchmarks/env_throughput.py [--seconds 3] [--scenario SA4]``
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import re
import time
from types import ModuleType

import numpy as np

import drone_charger_marl as dcm


def presample_ours(scenario: str, count: int, seed: int = 0) -> list[dict]:
    """Masked random actions, recorded along real episodes (so they are valid in replay)."""
    env = dcm.parallel_env(scenario=scenario, split="train")
    rng = np.random.default_rng(seed)
    obs, infos = env.reset(seed=seed)
    out = []
    while len(out) < count:
        dmask, cmask = infos["drone_0"]["action_mask"], infos["charger_0"]["action_mask"]
        choices = np.flatnonzero(dmask)
        a = int(rng.choice(choices)) if choices.size else 1
        cps = np.flatnonzero(cmask)
        ck = int(rng.choice(cps)) if cps.size else 0
        act = {
            "drone_0": (a, np.array([rng.uniform(4, 8)], np.float32)),
            "charger_0": (ck, np.array([rng.uniform(0, 10)], np.float32)),
        }
        out.append(act)
        obs, _, _, _, infos = env.step(act)
        if not env.agents:
            out.append(None)  # reset marker
            obs, infos = env.reset()
    return out


def run_ours(scenario: str, actions: list[dict], seconds: float) -> float:
    env = dcm.parallel_env(scenario=scenario, split="train")
    env.reset(seed=0)
    steps, k, n = 0, 0, len(actions)
    t0 = time.perf_counter()
    while True:
        act = actions[k]
        k = k + 1 if k + 1 < n else 0
        if act is None or not env.agents:
            env.reset()
            continue
        env.step(act)
        steps += 1
        if steps % 1000 == 0 and time.perf_counter() - t0 > seconds:
            break
    return steps / (time.perf_counter() - t0)


def latest_env_module(package: str, env: str) -> ModuleType:
    """``package.{env}_vN`` with the highest N installed: PettingZoo-style packages rename an env's
    module at each version (mpe2 1.2 ships ``simple_spread_v4`` only), so a pinned name breaks."""
    pkg = importlib.import_module(package)
    pattern = re.compile(rf"{re.escape(env)}_v(\d+)")
    versions = {
        int(match.group(1)): info.name
        for info in pkgutil.iter_modules(pkg.__path__)
        if (match := pattern.fullmatch(info.name))
    }
    if not versions:
        found = sorted(info.name for info in pkgutil.iter_modules(pkg.__path__))
        raise ModuleNotFoundError(f"env ({env!r}) has no {env}_vN module in {package}; it has {found}.")
    return importlib.import_module(f"{package}.{versions[max(versions)]}")


def run_mpe(seconds: float) -> float:
    simple_spread = latest_env_module("mpe2", "simple_spread")
    env = simple_spread.parallel_env(max_cycles=25)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = [{a: int(rng.integers(5)) for a in env.possible_agents} for _ in range(1000)]
    steps = 0
    t0 = time.perf_counter()
    while True:
        if not env.agents:
            env.reset()
        env.step(acts[steps % 1000])
        steps += 1
        if steps % 1000 == 0 and time.perf_counter() - t0 > seconds:
            break
    return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--scenario", default=None, help="one scenario (default: SA1 and SA4)")
    args = parser.parse_args()
    mpe = run_mpe(args.seconds)
    print(f"MPE {latest_env_module('mpe2', 'simple_spread').__name__}: {mpe:10.0f} steps/s")
    for scenario in [args.scenario] if args.scenario else ["SA1", "SA4"]:
        actions = presample_ours(scenario, 20_000)
        ours = run_ours(scenario, actions, args.seconds)
        print(
            f"drone_charger_v1 {scenario}: {ours:10.0f} steps/s  ratio {ours / mpe:5.1f}x MPE (goal >= 15x)"
        )


if __name__ == "__main__":
    main()
