"""The first policy: what an untrained HaDMC agent does, against GRD-ED on the same deployments.

Builds the agent exactly as ``dcmarl train HaDMC`` would (``build_for_scenario``, the ``cpu``
budget's config with ``--set`` overrides, seed 0), trains nothing, saves its actor and decoder as a
policy file and plays that with the leaderboard's episode runner on a split. Printed per scenario:
the first policy's mean objective, GRD-ED's, and on how many deployments the two are equal. With
``canonical_key="grd"`` and ``anchor_start`` (docs/hadmc.md) the first policy is GRD-ED's, which is
what a training run then starts from. The ``cpu`` budget's config is HaDMC's ``cpu`` recipe, whose
``select_by_critic`` acts by the (untrained) critic: pass ``--set select_by_critic=false`` to see
the actor's own first policy.

    python experiments/first_policy.py SA3 SR3 --set shield=true --set decision_features=true \\
        --set lookahead_features=true --set canonical_order=true --set table_code=circle \\
        --set defer_charging=true --set canonical_key=grd --set anchor_start=true \\
        --set select_by_critic=false
"""

from __future__ import annotations

import argparse
import pathlib
import tempfile

import numpy as np
import torch

from baselines.common.seeding import make_generators
from baselines.grd_ed import GRDEDPolicy
from drone_charger_marl.cli import config_override
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.standard_set import load_deployments
from hadmc.agent import build_for_scenario
from hadmc.config import budget_config
from hadmc.policy import HaDMCPolicy, save_policy
from leaderboard.competitors import get_budget


def first_policy_file(scenario: str, path: pathlib.Path, **overrides) -> pathlib.Path:
    """The untrained agent of the ``cpu`` budget's config (seed 0) with ``overrides``, as a policy file."""
    budget = get_budget("cpu")
    cfg = budget_config(budget.name, budget.env_steps, **overrides)
    setup = build_for_scenario(cfg, scenario, make_generators(0), torch.device("cpu"))
    agent = setup.agent
    save_policy(
        path,
        cfg,
        scenario,
        setup.obs_dim,
        setup.ranges,
        agent.td3.actor,
        agent.decoder,
        setup.shield,
        {"step": 0},
        agent.td3.critic,
    )
    return path


def compare(scenario: str, split: str, count: int | None, **overrides) -> dict[str, float]:
    """Mean objective of the first policy and of GRD-ED, and the deployments where they are equal."""
    deployments = load_deployments(scenario, split)[:count]
    with tempfile.TemporaryDirectory() as folder:
        policy = HaDMCPolicy(first_policy_file(scenario, pathlib.Path(folder) / "policy.pt", **overrides))
        first = np.array([run_episode(policy, d).metrics["objective"] for d in deployments])
    grd_ed = np.array([run_episode(GRDEDPolicy(), d).metrics["objective"] for d in deployments])
    return {
        "first": float(first.mean()),
        "grd_ed": float(grd_ed.mean()),
        "equal": int(np.sum(first == grd_ed)),
        "deployments": len(deployments),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="+")
    parser.add_argument("--split", default="test")
    parser.add_argument("--count", type=int, default=None, help="the split's first COUNT deployments (all)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", type=config_override)
    args = parser.parse_args(argv)
    for scenario in args.scenarios:
        found = compare(scenario, args.split, args.count, **dict(args.set))
        print(
            f"{scenario} {args.split}: first policy {found['first']:.6f}, GRD-ED {found['grd_ed']:.6f}, "
            f"equal on {found['equal']}/{found['deployments']}",
            flush=True,
        )


if __name__ == "__main__":
    main()
