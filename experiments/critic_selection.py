"""Does HaDMC's critic rank the discrete actions better than the actor's nearest row does?

Loads a run's last agent (``OUT/checkpoint.pt``) and plays its held-out train deployments (or the
test split) twice: greedily as trained (a_dis = the row nearest the actor's z), and with a_dis
chosen by the critic among the rows the (refined) mask allows (with ``canonical_order``, the
table's rows in the state's rank order), argmax_i Q1(s, [tanh(q_i), x]) with
the actor's x (Wolpertinger-style selection, Dulac-Arnold et al. 2015). Prints both objectives.

    python experiments/critic_selection.py runs/rate/HaDMC/SA1/seed0 [--split heldout|test]
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np
import torch

from baselines.common.checkpoint import load_checkpoint
from baselines.common.evaluation import JointAct, evaluate_objective
from baselines.common.seeding import make_generators
from baselines.common.splits import train_eval_split
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.standard_set import load_deployments
from hadmc.agent import HaDMCAgent, build_for_scenario, critic_choice, decode_action
from hadmc.config import HaDMCConfig
from hadmc.shield import Visits
from hadmc.trainer import RUN_KIND


def load_agent(run: pathlib.Path) -> tuple[HaDMCAgent, str, HaDMCConfig]:
    """The run's agent as its last checkpoint left it, built as the trainer builds it."""
    meta = json.loads((run / "config.json").read_text())
    cfg, scenario = HaDMCConfig.from_dict(meta["config"]), meta["scenario"]
    agent = build_for_scenario(cfg, scenario, make_generators(0), torch.device("cpu")).agent
    agent.load_state_dict(load_checkpoint(run / "checkpoint.pt", (RUN_KIND,))["agent"])
    return agent, scenario, cfg


def critic_selection(agent: HaDMCAgent) -> JointAct:
    """The agent's greedy action with a_dis replaced by the critic's best allowed row
    (``hadmc.agent.critic_choice``, what the ``select_by_critic`` option acts with)."""
    cfg, ranges = agent.cfg, agent.ranges
    codes = agent.decoder.codes_np()
    visits = Visits() if cfg.shield_memory else None

    def act(obs: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
        latent = agent.latent(obs)
        chosen = critic_choice(cfg, agent.td3.critic, codes, ranges, agent.shield, latent, mask, obs, visits)
        a_dis, time = decode_action(cfg, agent.decoder, ranges, agent.shield, chosen, mask, obs, visits)
        return a_dis, np.array([time], dtype=np.float32)

    return act


def split_deployments(scenario: str, cfg: HaDMCConfig, split: str) -> list[Deployment]:
    """``"heldout"``: the run's held-out train deployments (as the trainer set them aside); else the
    standard set's ``split``."""
    if split == "heldout":
        return train_eval_split(scenario, cfg.eval_deployments)[1]
    return load_deployments(scenario, split)


def compare(run: pathlib.Path, split: str = "heldout") -> dict[str, float]:
    """Mean objective of the greedy agent and of the critic's selection on ``split``."""
    agent, scenario, cfg = load_agent(run)
    deployments = split_deployments(scenario, cfg, split)
    return {
        "greedy": evaluate_objective(agent.greedy, deployments)["eval/objective"],
        "critic": evaluate_objective(critic_selection(agent), deployments)["eval/objective"],
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=pathlib.Path, help="a HaDMC training folder (holds checkpoint.pt)")
    parser.add_argument("--split", default="heldout", choices=["heldout", "test"])
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    scores = compare(args.run, args.split)
    print(
        f"{args.run} {args.split}: greedy {scores['greedy']:.6f}, critic's selection {scores['critic']:.6f}"
    )


if __name__ == "__main__":
    main()
