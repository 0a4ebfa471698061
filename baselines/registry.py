"""The hybrid-action baselines as leaderboard competitors: name -> make_policy and train.

``COMPETITOR_NAMES`` lists them; ``make_policy(name, scenario, checkpoint)`` and
``train(name, scenario, budget, seed, out_dir, *, device, resume, progress, **overrides)``
dispatch to ``baselines.sb3_agents`` (DQN, TD3, PPO-Mask), ``baselines.hppo`` (HPPO) and
``baselines.hyar`` (HyAR). Reference checkpoints ship as
``baselines/checkpoints/<name>/<scenario>.<zip|pt>`` (none are shipped yet).
"""

from __future__ import annotations

import functools
import pathlib
from collections.abc import Callable
from typing import Any

from drone_charger_marl.episodes import Policy
from drone_charger_marl.errors import CheckpointError, ConfigError, UnknownNameError

SB3_NAMES = ("DQN", "TD3", "PPO-Mask")
COMPETITOR_NAMES = (*SB3_NAMES, "HPPO", "HyAR")
DESCRIPTIONS = {
    "DQN": "SB3 DQN on Discrete(2m x 3): joint action x time {4, 6, 8} (the paper's adaptation).",
    "TD3": "SB3 TD3 on Box(-1, 1, (2,)): first output discretised into 2m joint actions (the paper's adaptation).",
    "PPO-Mask": "sb3-contrib MaskablePPO on Discrete(2m x 3) with the env's joint masks (not in the paper).",
    "HPPO": "HPPO (Fan et al. 2019): masked categorical + per-action Gaussian heads, one shared critic.",
    "HyAR": "HyAR (Li et al. 2022): TD3 in a learned latent action space (table + conditional VAE + dynamics).",
}
CHECKPOINT_DIR = pathlib.Path(__file__).parent / "checkpoints"


def _check(name: str) -> str:
    if name not in COMPETITOR_NAMES:
        raise UnknownNameError(f"baseline ({name!r}) is not one of {list(COMPETITOR_NAMES)}.")
    return name


def reference_checkpoint(name: str, scenario: str) -> str | None:
    """The shipped policy of ``name`` for ``scenario``, or None when none ships."""
    suffix = ".zip" if _check(name) in SB3_NAMES else ".pt"
    path = CHECKPOINT_DIR / name / f"{scenario}{suffix}"
    return str(path) if path.is_file() else None


def make_policy(name: str, scenario: str, checkpoint: str | None) -> Policy:
    """The deterministic policy of ``name`` from ``checkpoint`` (a file written by ``train``)."""
    _check(name)
    if checkpoint is None:
        checkpoint = reference_checkpoint(name, scenario)
        if checkpoint is None:
            raise CheckpointError(
                f"{name} has no reference checkpoint for {scenario!r}; pass a checkpoint (train one with "
                f"`dcmarl train {name} --scenario {scenario} --out DIR`)."
            )
    if name in SB3_NAMES:
        from baselines.sb3_agents import load_policy

        return load_policy(name, scenario, checkpoint)
    if name == "HPPO":
        from baselines.hppo.policy import load_policy as load_hppo

        return load_hppo(scenario, checkpoint)
    from baselines.hyar.policy import load_policy as load_hyar

    return load_hyar(scenario, checkpoint)


def train(
    name: str,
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
    """Train ``name`` on ``scenario`` for a leaderboard ``Budget``; the best policy's path.

    ``device``: ``auto`` runs on CPU (per-step acting with small MLPs is fastest there);
    ``cuda`` is passed to SB3 and to HyAR's networks, and refused by HPPO. ``threads``: torch's
    CPU threads (``set_torch_threads``); None (``dcmarl train``'s default) is 1, as these
    learners' numbers are not tested to be the same on several threads.
    """
    from baselines.common.device import set_torch_threads

    set_torch_threads(1 if threads is None else threads)
    _check(name)
    if name in SB3_NAMES:
        from baselines import sb3_agents

        cfg = sb3_agents.budget_config(
            name, budget.name, budget.env_steps, device="cpu" if device == "auto" else device, **overrides
        )
        return sb3_agents.train(name, scenario, cfg, seed, out_dir, resume=resume, progress=progress)
    if name == "HPPO":
        from baselines.hppo import config as hppo_config
        from baselines.hppo import train as hppo_train

        if device == "cuda":
            raise ConfigError("device ('cuda') is not supported by HPPO (CPU rollouts); use cpu or auto.")
        cfg = hppo_config.budget_config(budget.name, budget.env_steps, **overrides)
        return hppo_train.train(scenario, cfg, seed, out_dir, resume=resume, progress=progress)
    from baselines.hyar import config as hyar_config
    from baselines.hyar import train as hyar_train

    cfg = hyar_config.budget_config(budget.name, budget.env_steps, **overrides)
    return hyar_train.train(scenario, cfg, seed, out_dir, device=device, resume=resume, progress=progress)


def policy_factory(name: str) -> Callable[[str, str | None], Policy]:
    return functools.partial(make_policy, _check(name))


def train_factory(name: str) -> Callable[..., pathlib.Path]:
    return functools.partial(train, _check(name))


def reference_factory(name: str) -> Callable[[str], str | None]:
    return functools.partial(reference_checkpoint, _check(name))
