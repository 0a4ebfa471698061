"""Does HaDMC's embedding table collapse in pre-training? (docs/hadmc.md, "the table partly collapses")

Pre-trains one decoder with the cpu preset's sizes on a scenario's train deployments and prints
the distance of every tanh(q) row to its nearest other row, and how often uniform z decodes to
each row. ``--target detached`` stops L1's gradient through its target a_emb (the table then
learns only through the encoder's input) to test whether the target is what pulls rows together.

    python experiments/table_collapse.py --scenario SA1 --target trained
    python experiments/table_collapse.py --scenario SA1 --target detached
    python experiments/table_collapse.py --scenario SA1 --steps 0     # the initial table
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

import hadmc.pretrain as pretrain
from baselines.common.splits import train_eval_split
from drone_charger_marl.joint import JointEnv
from hadmc.agent import build_decoder
from hadmc.config import budget_config


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="SA1")
    p.add_argument("--target", choices=("trained", "detached"), default="trained")
    p.add_argument("--steps", type=int, default=None, help="decoder steps (default: the cpu preset's)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    torch.set_num_threads(1)
    # the plain cpu preset: HaDMC's cpu recipe freezes the table (freeze_table), which is what is studied here
    cfg = budget_config("cpu", 40_000, "full", recipe=False)
    steps = cfg.pretrain_steps if args.steps is None else args.steps
    train_deps, _ = train_eval_split(args.scenario, cfg.eval_deployments)
    env = JointEnv(deployments=train_deps)
    rng = np.random.default_rng(args.seed)
    data = pretrain.collect_random_transitions(env, cfg.pretrain_buffer_size, rng, args.seed)
    generator = torch.Generator().manual_seed(args.seed)
    decoder = build_decoder(cfg, int(env.observation_space.shape[0]), env.m, generator)
    trainer = pretrain.DecoderTrainer(decoder, cfg, generator, torch.device("cpu"))
    if args.target == "detached":
        paper_l1 = pretrain.reconstruction_loss
        pretrain.reconstruction_loss = lambda eh, e, ch, c, a: paper_l1(eh, e.detach(), ch, c, a)
    trainer.fit(data, steps, np.random.default_rng(args.seed))
    with torch.no_grad():
        rows = decoder.table.codes().numpy()
    dist = np.linalg.norm(rows[:, None] - rows[None], axis=-1)
    np.fill_diagonal(dist, np.inf)
    z = np.random.default_rng(args.seed + 1).uniform(-1, 1, (10_000, cfg.kappa1))
    with torch.no_grad():
        out = decoder.discrete(torch.as_tensor(z, dtype=torch.float32)).numpy()
    print(f"{args.scenario}, L1 target {args.target}, {steps} decoder steps, {len(rows)} rows")
    print("  nearest-row distance per row:", [round(float(d), 3) for d in dist.min(axis=1)])
    print(
        "  output frequencies of uniform z:",
        [round(float(f), 3) for f in np.bincount(out, minlength=len(rows)) / len(out)],
    )


if __name__ == "__main__":
    main()
