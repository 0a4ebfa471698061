"""What acting costs: ``policy.act`` per stage for every registered competitor, on one scenario.

    python benchmarks/act_cost.py [--scenario SA4] [--deployments 10]

Plays each competitor's policy (shipped reference checkpoints for learned ones; a learned
competitor that ships none is listed as skipped) on the first ``--deployments`` test deployments
of ``--scenario``, one torch thread, and times every ``act`` call and every ``reset`` (a policy
may plan there, as OPT does) apart. Printed per competitor: median and 95th-percentile ms per
stage, stages/s, the mean reset cost; the goal is a median of at most 2 ms per stage. The last
line reads ``act_cost: <scenario> slowest <name> <ms> ms per stage (goal <= 2 ms)``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from drone_charger_marl.episodes import run_episode
from drone_charger_marl.errors import CheckpointError
from drone_charger_marl.standard_set import load_deployments
from leaderboard.competitors import competitor_names, get_competitor

GOAL_MS = 2.0


class TimedPolicy:
    """Wraps a policy and records how long each ``reset`` and ``act`` takes."""

    def __init__(self, policy) -> None:  # noqa: ANN001
        self.policy = policy
        self.act_s: list[float] = []
        self.reset_s: list[float] = []

    def reset(self, env) -> None:  # noqa: ANN001
        t = time.perf_counter()
        self.policy.reset(env)
        self.reset_s.append(time.perf_counter() - t)

    def act(self, observations, infos):  # noqa: ANN001, ANN201
        t = time.perf_counter()
        actions = self.policy.act(observations, infos)
        self.act_s.append(time.perf_counter() - t)
        return actions


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenario", default="SA4")
    p.add_argument("--deployments", type=int, default=10)
    args = p.parse_args()
    torch.set_num_threads(1)
    deployments = load_deployments(args.scenario, "test")[: args.deployments]
    slowest = ("", 0.0)
    print(f"{'competitor':<12} {'median ms':>10} {'p95 ms':>8} {'stages/s':>10} {'reset ms':>10}")
    for name in competitor_names():
        comp = get_competitor(name)
        try:
            policy = TimedPolicy(comp.policy(args.scenario))
        except CheckpointError:
            print(f"{name:<12} skipped: no reference checkpoint for {args.scenario}")
            continue
        for d in deployments:
            run_episode(policy, d, seed=0, observation_only=comp.observation_only)
        acts = np.array(policy.act_s) * 1e3
        median = float(np.median(acts))
        print(
            f"{name:<12} {median:>10.3f} {np.percentile(acts, 95):>8.3f} {1e3 / acts.mean():>10.0f} "
            f"{1e3 * np.mean(policy.reset_s):>10.1f}",
            flush=True,
        )
        if median > slowest[1]:
            slowest = (name, median)
    print(
        f"act_cost: {args.scenario} slowest {slowest[0]} {slowest[1]:.3f} ms per stage (goal <= {GOAL_MS:g} ms)"
    )


if __name__ == "__main__":
    main()
