"""How often does the mask, not the actor, choose HaDMC's discrete action?

The decoder plays the table row nearest the actor's z among the rows the (refined) mask allows
(docs/hadmc.md). Where the shield or the env's mask forbids z's nearest row over all rows, another
row is executed, and the critic, which sees z, learns the value of that other row at z. This loads a
run's last agent (``OUT/checkpoint.pt``, as ``critic_selection`` does), plays it greedily on its
held-out train deployments (or the test split) and counts the stages whose executed row is not z's
nearest row; ``--explore`` plays the exploring policy instead (its z with the training noise: the
latents the replay holds, so it refuses runs with ``relabel_latent``, whose stored z are changed).

    python experiments/executed_rows.py runs/fixed/HaDMC/SR3/seed0 [--split heldout|test] [--explore]
"""

from __future__ import annotations

import argparse
import pathlib
from collections.abc import Sequence

import numpy as np
import torch

from drone_charger_marl.deployment import Deployment
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import JointEnv
from experiments.critic_selection import load_agent, split_deployments
from hadmc.agent import HaDMCAgent
from hadmc.decoder import nearest_action


def overridden_stages(
    agent: HaDMCAgent, deployments: Sequence[Deployment], explore: bool = False
) -> tuple[int, int]:
    """(stages whose executed row is not z's nearest row, all stages), one episode per deployment."""
    cfg = agent.cfg
    if explore and cfg.relabel_latent:
        raise ConfigError(
            f"explore (True) needs the stored z unchanged; this run has relabel_latent ({cfg.relabel_latent!r})."
        )
    codes = agent.decoder.codes_np()
    overridden = stages = 0
    for deployment in deployments:
        env = JointEnv(deployments=[deployment])
        obs, info = env.reset(seed=0)
        done = False
        while not done:
            if explore:
                (a_dis, time), latent = agent.explore(obs, info["action_mask"])
            else:
                latent = agent.latent(obs)
                a_dis, time = agent.to_env_action(latent, info["action_mask"], obs)
            nearest = nearest_action(latent[: cfg.kappa1].astype(np.float64), codes, None)
            overridden += nearest != agent.table_row(a_dis, obs)
            stages += 1
            obs, _, terminated, truncated, info = env.step((a_dis, time))
            done = terminated or truncated
    return overridden, stages


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=pathlib.Path, help="a HaDMC training folder (holds checkpoint.pt)")
    parser.add_argument("--split", default="heldout", choices=["heldout", "test"])
    parser.add_argument("--explore", action="store_true", help="the exploring policy, not the greedy one")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    agent, scenario, cfg = load_agent(args.run)
    overridden, stages = overridden_stages(agent, split_deployments(scenario, cfg, args.split), args.explore)
    policy = "exploring" if args.explore else "greedy"
    print(
        f"{args.run} {args.split}, {policy}: {overridden}/{stages} stages ({overridden / stages:.2f}) "
        "execute a row other than z's nearest"
    )


if __name__ == "__main__":
    main()
