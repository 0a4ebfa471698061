"""HaDMC and its two ablations as leaderboard competitors: ``competitors()`` lists them."""

from __future__ import annotations

import functools
import pathlib
from typing import Any

from drone_charger_marl.episodes import Policy
from drone_charger_marl.errors import CheckpointError, ConfigError
from drone_charger_marl.protocol import Competitor, TrainOptions
from hadmc.config import VARIANT_NAMES, VARIANTS, VERSION, budget_config

CHECKPOINT_DIR = pathlib.Path(__file__).parent / "checkpoints"
"""Reference checkpoints ship as ``checkpoints/<competitor name>/<scenario>.pt``."""


def _check_variant(variant: str) -> str:
    if variant not in VARIANTS:
        raise ConfigError(f"variant ({variant!r}) must be one of {VARIANTS}.")
    return variant


def reference_checkpoint(variant: str, scenario: str) -> str | None:
    """The shipped policy of ``variant`` for ``scenario``, or None when none ships."""
    path = CHECKPOINT_DIR / VARIANT_NAMES[_check_variant(variant)] / f"{scenario}.pt"
    return str(path) if path.is_file() else None


def make_policy(variant: str, scenario: str, checkpoint: str | None) -> Policy:
    """A greedy policy loaded from ``checkpoint`` (a ``policy.pt`` written by training)."""
    from hadmc.policy import HaDMCPolicy

    _check_variant(variant)
    if checkpoint is None:
        checkpoint = reference_checkpoint(variant, scenario)
        if checkpoint is None:
            raise CheckpointError(
                f"{VARIANT_NAMES[variant]} has no reference checkpoint for {scenario!r}; pass a checkpoint "
                f"(train one with `dcmarl train {VARIANT_NAMES[variant]} --scenario {scenario} --out DIR`)."
            )
    policy = HaDMCPolicy(checkpoint, scenario)
    if policy.cfg.variant != variant:
        raise CheckpointError(
            f"checkpoint ({checkpoint!r}) holds {VARIANT_NAMES[policy.cfg.variant]}, not {VARIANT_NAMES[variant]}."
        )
    return policy


def train(
    variant: str, scenario: str, budget: Any, seed: int, out_dir: str | pathlib.Path, options: TrainOptions
) -> pathlib.Path:
    """Train ``variant`` on ``scenario`` for a leaderboard ``Budget``; the best policy's path.

    ``options.threads``: torch's CPU threads; None takes every core here (``dcmarl train``'s
    default), as a HaDMC run's numbers do not depend on the thread count (docs/hadmc.md,
    "Training runs"). ``options.overrides`` are config fields (``budget_config`` names unknown ones).
    """
    from baselines.common.device import machine_cores
    from hadmc.trainer import train_hadmc

    threads = machine_cores() if options.threads is None else options.threads
    cfg = budget_config(budget.name, budget.env_steps, _check_variant(variant), **options.overrides)
    return train_hadmc(
        scenario,
        cfg,
        seed,
        out_dir,
        device=options.device,
        resume=options.resume,
        progress=options.progress,
        threads=threads,
    ).policy_path


def config_changes(variant: str, checkpoint: str, budget: str) -> dict[str, tuple[Any, Any]]:
    """``Competitor.config_changes``: where ``checkpoint``'s config is not ``variant``'s at ``budget``."""
    from baselines.common.budget import checkpoint_config_changes
    from drone_charger_marl.protocol import get_budget
    from hadmc.policy import POLICY_KIND

    registered = budget_config(budget, get_budget(budget).env_steps, _check_variant(variant))
    return checkpoint_config_changes(checkpoint, POLICY_KIND, registered)


DESCRIPTIONS = {
    "full": "HaDMC: TD3 latent policy + embedding table + AAE decoder with mutual learning (paper).",
    "no_aae": "HaDMC-AAE ablation: no AAE, the latent x is the time itself.",
    "no_ml": "HaDMC-ML ablation: table and AAE trained apart, unconditioned discriminator.",
}
"""One line per variant, shown by the leaderboard (docs/hadmc.md)."""


def competitors() -> list[Competitor]:
    """HaDMC and its two ablations, one learned competitor of knowledge ``none`` per variant, at
    ``hadmc.config.VERSION``."""
    return [
        Competitor(
            name,
            "learned",
            VERSION,
            functools.partial(make_policy, variant),
            DESCRIPTIONS[variant],
            train=functools.partial(train, variant),
            reference_checkpoint=functools.partial(reference_checkpoint, variant),
            knowledge="none",
            config_changes=functools.partial(config_changes, variant),
        )
        for variant, name in VARIANT_NAMES.items()
    ]
