"""HaDMC's TD3 update on one torch thread against ``--threads``, same run, and whether the two
give the same bits.

``dcmarl train --threads N`` lets one run use N cores. That is worth it only if the update (the
bulk of a step: batch 256 through 256-wide networks) gets faster, and is allowed only if the run
stays the same run: ``NarrowLinear`` keeps the few-output layers' weight gradients on one thread
for that. This builds the agent of ``--budget``'s config (default ``cpu``;
untrained, seed 0, CPU), fills its replay with exploring transitions, then, from the same start,
times ``--updates`` updates on one thread and on ``--threads`` (alternating ``--repeats`` times;
medians) and compares every network's weights after them.

Printed: ms per update each way, the speed-up, and whether the weights are equal bit for bit.
Goal: speed-up >= 1.5x on two threads, weights equal.

Run: ``python benchmarks/update_threads.py [--scenario SR4] [--threads 2] [--updates 200]``
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import torch


def main() -> None:
    from baselines.common.device import set_torch_threads
    from baselines.common.seeding import make_generators
    from hadmc.agent import build_for_scenario, exploring_transitions
    from hadmc.config import budget_config

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="SR4")
    parser.add_argument("--budget", default="cpu")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--updates", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    set_torch_threads(1)
    cfg = budget_config(args.budget, 40_000)
    setup = build_for_scenario(cfg, args.scenario, make_generators(0), torch.device("cpu"))
    agent, env = setup.agent, setup.env
    replay = agent.new_replay(cfg.buffer_size)
    for transition in exploring_transitions(agent, env, 2_000):
        replay.add(*transition)
    start = copy.deepcopy((agent.td3.state_dict(), agent.gens.state_dict()))

    def run(threads: int) -> tuple[float, dict]:
        set_torch_threads(threads)
        agent.td3.load_state_dict(copy.deepcopy(start[0]))
        agent.gens.load_state_dict(copy.deepcopy(start[1]))
        t = time.perf_counter()
        for _ in range(args.updates):
            agent.update(replay)
        return 1000 * (time.perf_counter() - t) / args.updates, copy.deepcopy(agent.td3.state_dict())

    times: dict[int, list[float]] = {1: [], args.threads: []}
    weights: dict[int, dict] = {}
    for _ in range(args.repeats):
        for threads in times:
            ms, weights[threads] = run(threads)
            times[threads].append(ms)
    one, many = statistics.median(times[1]), statistics.median(times[args.threads])
    nets = ("actor", "critic", "actor_target", "critic_target")
    same = all(
        torch.equal(weights[1][n][k], weights[args.threads][n][k]) for n in nets for k in weights[1][n]
    )
    print(f"{args.scenario} ({args.budget}), {args.updates} updates x {args.repeats}:")
    print(f"  1 thread   {one:6.2f} ms per update  (runs: {', '.join(f'{v:.2f}' for v in times[1])})")
    print(
        f"  {args.threads} threads  {many:6.2f} ms per update  "
        f"(runs: {', '.join(f'{v:.2f}' for v in times[args.threads])})"
    )
    print(f"speed-up {one / many:.2f}x (goal >= 1.5x on 2 threads); weights equal bit for bit: {same}")


if __name__ == "__main__":
    main()
