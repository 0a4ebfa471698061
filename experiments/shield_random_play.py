"""How often does a random policy die under the env's mask, and under HaDMC's shield?

The measurement behind docs/hadmc.md ("Why HaDMC fails beyond 10 PoIs"): a random joint policy that
observes with probability 0.8 when observing is allowed (otherwise a uniform allowed joint action;
times uniform in their ranges) plays the first 200 episodes of a scenario's train split twice: with
the env's mask and with ``hadmc.shield`` (plus the ``mask_idle_rendezvous`` refinement, as in the
cpu preset). Prints the outcomes (success, failure by cause, truncation) of each.

    python experiments/shield_random_play.py SA1 SA4 SR4
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

from baselines.common.time_map import TimeMap
from drone_charger_marl.joint import JointEnv
from drone_charger_marl.standard_set import load_deployments
from hadmc.agent import refine_mask
from hadmc.config import HaDMCConfig
from hadmc.shield import Shield


def play(scenario: str, shielded: bool, episodes: int, seed: int) -> collections.Counter[str]:
    deployments = load_deployments(scenario, "train")
    env = JointEnv(deployments=deployments)
    shield = Shield.from_params(env.m, deployments[0].params) if shielded else None
    cfg = HaDMCConfig(mask_idle_rendezvous=shielded, shield=shielded)
    ranges = TimeMap.from_params(env.m, deployments[0].params)
    rng = np.random.default_rng(seed)
    outcomes: collections.Counter[str] = collections.Counter()
    for episode in range(episodes):
        obs, info = env.reset(seed=seed + episode)
        while True:
            mask = refine_mask(cfg, env.m, shield, info["action_mask"], obs)
            allowed = np.flatnonzero(mask)
            observe = allowed[allowed >= env.m]
            a_dis = int(rng.choice(observe if observe.size and rng.random() < 0.8 else allowed))
            time = ranges.to_time(a_dis, rng.uniform(-1.0, 1.0))
            if shield is not None:
                time = shield.clamp_time(obs, a_dis, time)
            obs, _, term, trunc, info = env.step((a_dis, np.array([time])))
            if term or trunc:
                sim = env.sim
                outcomes[
                    "success" if sim.success else (f"failed ({sim.failure})" if sim.failed else "truncated")
                ] += 1
                break
    return outcomes


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenarios", nargs="+")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    for scenario in args.scenarios:
        for shielded in (False, True):
            outcomes = play(scenario, shielded, args.episodes, args.seed)
            label = "shield" if shielded else "env mask"
            print(f"{scenario} {label:8s} " + ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items())))


if __name__ == "__main__":
    main()
