"""Does TD3's Polyak-averaged (target) actor play better than the actor it averages?

The target actor is an exponential moving average of the actor (rate ``tau`` per actor step), the
kind of weight average that often generalises better than the last iterate. Training is the same
either way; only the network that acts would change. This loads a run's last agent
(``OUT/checkpoint.pt``) and plays its held-out train deployments and the test split with each.

    python experiments/polyak_actor.py runs/alr1e4/HaDMC/SA4/seed1 [more runs ...]
"""

from __future__ import annotations

import argparse
import pathlib

import torch

from baselines.common.evaluation import evaluate_objective
from experiments.critic_selection import load_agent, split_deployments

SPLITS = ("heldout", "test")


def compare(run: pathlib.Path) -> dict[str, float]:
    """Mean objective of the actor and of the target actor, keys ``"{actor|target}/{split}"``."""
    agent, scenario, cfg = load_agent(run)
    deployments = {split: split_deployments(scenario, cfg, split) for split in SPLITS}
    scores = {
        f"actor/{s}": evaluate_objective(agent.greedy, d)["eval/objective"] for s, d in deployments.items()
    }
    agent.td3.actor.load_state_dict(agent.td3.actor_target.state_dict())
    for split, deps in deployments.items():
        scores[f"target/{split}"] = evaluate_objective(agent.greedy, deps)["eval/objective"]
    return scores


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "runs", type=pathlib.Path, nargs="+", help="HaDMC training folders (hold checkpoint.pt)"
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    for run in args.runs:
        s = compare(run)
        ratio = s["target/test"] / s["actor/test"] if s["actor/test"] > 0 else float("nan")
        print(
            f"{run}: actor held-out {s['actor/heldout']:.6f} test {s['actor/test']:.6f} | target actor "
            f"held-out {s['target/heldout']:.6f} test {s['target/test']:.6f} | test ratio {ratio:.4f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
