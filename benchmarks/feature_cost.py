"""What HaDMC's decision features cost inside one TD3 update, measured against the whole update.

With ``decision_features`` (and ``lookahead_features``, ``canonical_order``, as in docs/hadmc.md's
``runs/fixed`` recipe) every network reads ``features(s)``: an update computes them for its two
batches (obs, next_obs; ``hadmc.features`` caches each batch once). This builds that agent for a
scenario (untrained, seed 0, one torch thread, CPU), fills a replay with its exploring transitions,
then times ``--updates`` TD3 updates and, on the same batches, the two feature computations alone.
Printed: ms per update, ms of features per update, and their share. Goal: share <= 0.15 (the
features are a fixed per-state computation; the networks should dominate).

Run: ``python benchmarks/feature_cost.py [--scenario SR4] [--updates 200] [--repeats 3]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

RECIPE = {
    "shield": True,
    "shield_memory": True,
    "decision_features": True,
    "lookahead_features": True,
    "canonical_order": True,
    "table_code": "circle",
}


def measure(scenario: str, updates: int, repeats: int) -> tuple[float, float]:
    """(median ms per TD3 update, median ms of the two batches' features per update)."""
    from baselines.common.replay import ReplayBuffer
    from baselines.common.seeding import make_generators
    from hadmc.agent import build_for_scenario
    from hadmc.config import budget_config

    cfg = budget_config("cpu", 40_000, recipe=False, **RECIPE)  # the plain preset + the runs/fixed features
    setup = build_for_scenario(cfg, scenario, make_generators(0), torch.device("cpu"))
    agent, env = setup.agent, setup.env
    replay = ReplayBuffer(cfg.buffer_size, setup.obs_dim, agent.latent_dim)
    obs, info = env.reset(seed=0)
    for _ in range(2_000):
        env_action, stored = agent.explore(obs, info["action_mask"])
        next_obs, reward, term, trunc, info = env.step(env_action)
        replay.add(obs, stored, float(reward), next_obs, float(term))
        obs = next_obs
        if term or trunc:
            obs, info = env.reset()
    features = agent.td3.critic.features
    update_ms, feature_ms = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(updates):
            agent.update(replay)
        update_ms.append(1000 * (time.perf_counter() - t) / updates)
        batches = [replay.sample(cfg.batch_size, agent.gens.numpy, agent.device) for _ in range(updates)]
        t = time.perf_counter()
        with torch.no_grad():
            for batch in batches:
                features._compute(batch["obs"])
                features._compute(batch["next_obs"])
        feature_ms.append(1000 * (time.perf_counter() - t) / updates)
    return statistics.median(update_ms), statistics.median(feature_ms)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="SR4")
    parser.add_argument("--updates", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    update, feature = measure(args.scenario, args.updates, args.repeats)
    share = feature / update
    print(f"{args.scenario}: TD3 update {update:.1f} ms, its features {feature:.1f} ms, share {share:.2f}")
    print(f"goal share <= 0.15: {'met' if share <= 0.15 else 'not met'}")


if __name__ == "__main__":
    main()
