"""Does the table's collapse hold HaDMC back? Train HaDMC with the embedding table frozen at its init.

docs/hadmc.md ("the table partly collapses") measured that the paper's L1 pulls table rows together
in pre-training (nearest-row distance 0.926 -> 0.021 on SA1). This trains the `cpu` HaDMC exactly as
`dcmarl train HaDMC` does, except that pre-training's L1 optimiser leaves the table out: the rows stay
at their N(0, 1)-clipped init (nearest rows 0.2-1.0 apart, against 0.004 after the paper's L1), the
AAE is still trained with the discriminator conditioned on (a_emb, s). The table is trained by
nothing else, so this is the one change (the rebuilt L1 optimiser is torch's plain Adam, the same
algorithm as the trainer's fused kernel; the runs in docs/hadmc.md used this script as it is).

    python experiments/frozen_table.py --scenario SA1 --seed 0 --out runs/frozen/SA1/seed0
    dcmarl evaluate HaDMC --scenario SA1 --split test --seed 0 \
        --checkpoint runs/frozen/SA1/seed0/policy.pt --out runs/frozen/SA1/seed0/submission.json
    python experiments/frozen_table.py --summary runs/frozen runs/reproduce/HaDMC/cpu

``--summary`` is ``experiments/summary.py``: per folder and scenario, the test objective / optimum
over the seeds found (``<folder>/<scenario>/seed<K>/submission.json``, each verified by replay) with
the leaderboard's 95% bootstrap CI over seeds and deployments, and the successes per seed.
"""

from __future__ import annotations

import argparse
import pathlib

import torch

import hadmc.pretrain as pretrain
from leaderboard.competitors import Budget, get_competitor

try:  # run as a script from the repository root, or imported as experiments.frozen_table
    from summary import summarise  # type: ignore[import-not-found]
except ImportError:
    from experiments.summary import summarise


def _freeze_table() -> None:
    """Rebuild the L1 optimiser of every DecoderTrainer over the encoder and decoder only."""
    paper_init = pretrain.DecoderTrainer.__init__

    def init(self, decoder, cfg, generator, device) -> None:  # type: ignore[no-untyped-def]
        paper_init(self, decoder, cfg, generator, device)
        aae = decoder.aae
        params = list(aae.encoder.parameters()) + list(aae.decoder.parameters())
        self.recon_opt = torch.optim.Adam(params, lr=cfg.decoder_lr)
        decoder.table.weight.requires_grad_(False)

    pretrain.DecoderTrainer.__init__ = init  # type: ignore[method-assign]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="SA1")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", help="run folder (required unless --summary)")
    p.add_argument("--summary", nargs="+", type=pathlib.Path, help="summarise these folders instead")
    args = p.parse_args()
    if args.summary:
        for folder in args.summary:
            summarise(folder)
        return
    if args.out is None:
        p.error("--out is required to train")
    torch.set_num_threads(1)
    _freeze_table()
    get_competitor("HaDMC").train(
        args.scenario, Budget("cpu", 40_000), args.seed, args.out, device="cpu", progress=False
    )


if __name__ == "__main__":
    main()
