"""A run's last agent as a policy file that acts with ``select_by_critic``.

``select_by_critic`` leaves training unchanged, so a run trained without it can be scored with it:
this loads ``RUN/checkpoint.pt`` (the last agent), turns the option on, and writes a policy file
holding the actor, the decoder and the critic. ``dcmarl evaluate HaDMC --checkpoint OUT`` then
scores it and writes a submission that verifies by replay, like any other.

    python experiments/critic_policy.py runs/rowf/HaDMC/SR4/seed0 OUT.pt
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib

import torch

from baselines.common.checkpoint import load_checkpoint
from baselines.common.seeding import make_generators
from hadmc.agent import build_for_scenario
from hadmc.config import HaDMCConfig
from hadmc.policy import save_policy
from hadmc.trainer import RUN_KIND


def write_critic_policy(run: pathlib.Path, path: pathlib.Path) -> pathlib.Path:
    """``run``'s last agent with ``select_by_critic`` on, saved as a policy file at ``path``."""
    meta = json.loads((run / "config.json").read_text())
    cfg = dataclasses.replace(HaDMCConfig.from_dict(meta["config"]), select_by_critic=True)
    setup = build_for_scenario(cfg, meta["scenario"], make_generators(0), torch.device("cpu"))
    saved = load_checkpoint(run / "checkpoint.pt", (RUN_KIND,))
    agent = setup.agent
    agent.load_state_dict(saved["agent"])
    info = {"step": int(saved["loop"]["counters"]["steps"]), "seed": meta["seed"], "from": str(run)}
    save_policy(
        path,
        cfg,
        meta["scenario"],
        setup.obs_dim,
        setup.ranges,
        agent.td3.actor,
        agent.decoder,
        setup.shield,
        info,
        agent.td3.critic,
    )
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=pathlib.Path, help="a HaDMC training folder (holds checkpoint.pt)")
    parser.add_argument("out", type=pathlib.Path, help="the policy file to write")
    args = parser.parse_args(argv)
    print(f"wrote {write_critic_policy(args.run, args.out)}")


if __name__ == "__main__":
    main()
