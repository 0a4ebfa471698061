"""HaDMC and its two ablations as leaderboard competitors: ``make_policy`` and ``train`` per variant."""

from __future__ import annotations

import functools
import pathlib
from collections.abc import Callable
from typing import Any

from drone_charger_marl.episodes import Policy
from drone_charger_marl.errors import CheckpointError, ConfigError
from hadmc.config import VARIANT_NAMES, VARIANTS, budget_config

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
    variant: str,
    scenario: str,
    budget: Any,
    seed: int,
    out_dir: str | pathlib.Path,
    *,
    device: str = "auto",
    resume: bool = False,
    progress: bool = True,
    threads: int | None = 1,
    **overrides: Any,
) -> pathlib.Path:
    """Train ``variant`` on ``scenario`` for a leaderboard ``Budget``; the best policy's path.

    ``threads``: torch's CPU threads; None takes every core here (``dcmarl train``'s default), as a
    HaDMC run's numbers do not depend on the thread count (docs/hadmc.md, "Training runs")."""
    from baselines.common.device import machine_cores
    from hadmc.trainer import train_hadmc

    if threads is None:
        threads = machine_cores()

    cfg = budget_config(budget.name, budget.env_steps, _check_variant(variant), **overrides)
    return train_hadmc(
        scenario, cfg, seed, out_dir, device=device, resume=resume, progress=progress, threads=threads
    ).policy_path


def policy_factory(variant: str) -> Callable[[str, str | None], Policy]:
    return functools.partial(make_policy, _check_variant(variant))


def train_factory(variant: str) -> Callable[..., pathlib.Path]:
    return functools.partial(train, _check_variant(variant))


def reference_factory(variant: str) -> Callable[[str], str | None]:
    return functools.partial(reference_checkpoint, _check_variant(variant))
