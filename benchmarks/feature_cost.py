"""What HaDMC's decision features cost per env step, with the feature replay against without it.

With ``decision_features`` every network reads ``features(s)``. On a plain replay each TD3 update
computes them for its two batches (obs, next_obs; ``hadmc.features`` caches each batch once). The
trainer's replay (``hadmc.feature_replay``) computes them once per stored state instead, when the
transition is stored, and the update reads them. This builds the agent of ``--budget``'s config
(default ``cpu``: HaDMC's cpu recipe; untrained, seed 0, one torch thread, CPU), fills both
replays with the same exploring transitions, then times, in the same run, ``--updates`` updates
on each, the features of the plain replay's batches alone, and the feature replay's storing.

Printed: ms per update on each, the features' ms inside the plain update, the feature replay's ms
per stored transition, and the features' share of an env step's learning (update + storing) each
way. Goal: share <= 0.15 with the feature replay (a fixed per-state computation; the networks
should dominate).

Run: ``python benchmarks/feature_cost.py [--scenario SR4] [--updates 200] [--repeats 3]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch


def measure(scenario: str, budget: str, updates: int, repeats: int) -> dict[str, float]:
    """Medians over ``repeats``, in ms: plain and feature-replay update, features inside the plain
    update, features per transition the feature replay stores."""
    from baselines.common.replay import ReplayBuffer
    from baselines.common.seeding import make_generators
    from hadmc.agent import build_for_scenario, exploring_transitions
    from hadmc.config import budget_config

    cfg = budget_config(budget, 40_000)
    setup = build_for_scenario(cfg, scenario, make_generators(0), torch.device("cpu"))
    agent, env = setup.agent, setup.env
    features = getattr(agent.td3.critic, "features", None)
    if features is None:
        raise SystemExit(f"budget {budget!r}'s HaDMC config has no decision_features; nothing to time.")
    transitions = exploring_transitions(agent, env, 2_000)
    plain = ReplayBuffer(cfg.buffer_size, setup.obs_dim, agent.latent_dim)
    for t in transitions:
        plain.add(*t)
    out: dict[str, list[float]] = {"plain": [], "stored": [], "features": [], "storing": []}
    for _ in range(repeats):
        t0 = time.perf_counter()
        stored = agent.new_replay(cfg.buffer_size)
        for t in transitions:
            stored.add(*t)
        out["storing"].append(1000 * (time.perf_counter() - t0) / len(transitions))
        for name, replay in (("plain", plain), ("stored", stored)):
            t0 = time.perf_counter()
            for _ in range(updates):
                agent.update(replay)
            out[name].append(1000 * (time.perf_counter() - t0) / updates)
        batches = [plain.sample(cfg.batch_size, agent.gens.numpy, agent.device) for _ in range(updates)]
        t0 = time.perf_counter()
        with torch.no_grad():
            for batch in batches:
                features._compute(batch["obs"])
                features._compute(batch["next_obs"])
        out["features"].append(1000 * (time.perf_counter() - t0) / updates)
    return {k: statistics.median(v) for k, v in out.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="SR4")
    parser.add_argument("--budget", default="cpu")
    parser.add_argument("--updates", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    ms = measure(args.scenario, args.budget, args.updates, args.repeats)
    # storing a transition computes one new state's features (its obs is the last one's next_obs)
    plain_share = ms["features"] / ms["plain"]
    stored_share = ms["storing"] / (ms["stored"] + ms["storing"])
    print(
        f"{args.scenario} ({args.budget}): update on a plain replay {ms['plain']:.1f} ms, of it the "
        f"features {ms['features']:.1f} ms (share {plain_share:.2f})"
    )
    print(
        f"  feature replay: update {ms['stored']:.1f} ms + storing {ms['storing']:.2f} ms per transition "
        f"(features' share {stored_share:.2f}); learning per env step "
        f"{(ms['stored'] + ms['storing']) / ms['plain']:.2f}x the plain replay's"
    )
    print(f"goal share <= 0.15 with the feature replay: {'met' if stored_share <= 0.15 else 'not met'}")


if __name__ == "__main__":
    main()
