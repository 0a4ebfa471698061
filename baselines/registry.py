"""The hybrid-action baselines as leaderboard competitors: ``competitors()`` lists them.

DQN and TD3 run on ``baselines.sb3_agents``, HPPO and PPO-Mask on the PPO core ``baselines.ppo``
(two configurations of it) and HyAR on ``baselines.hyar``; each is one row of ``BASELINES`` (how to
load its policy, how to train it, its version), and nothing of a learner is imported until one of
its policies is made or trained. Reference checkpoints ship as
``baselines/checkpoints/<name>/<scenario>.pt``.
"""

from __future__ import annotations

import dataclasses
import functools
import pathlib
from collections.abc import Callable
from typing import Any

from drone_charger_marl.episodes import Policy
from drone_charger_marl.errors import CheckpointError, UnknownNameError
from drone_charger_marl.protocol import Budget, Competitor, TrainOptions, get_budget

VERSION = "1.0"
CHECKPOINT_DIR = pathlib.Path(__file__).parent / "checkpoints"


def _sb3_load(name: str, scenario: str, checkpoint: str) -> Policy:
    from baselines.sb3_agents import load_policy

    return load_policy(name, scenario, checkpoint)


def _sb3_train(
    name: str, scenario: str, budget: Budget, seed: int, out_dir: pathlib.Path, options: TrainOptions
) -> pathlib.Path:
    from baselines import sb3_agents

    device = "cpu" if options.device == "auto" else options.device  # small MLPs act fastest on CPU
    cfg = sb3_agents.budget_config(name, budget.name, budget.env_steps, device=device, **options.overrides)
    return sb3_agents.train(
        name, scenario, cfg, seed, out_dir, resume=options.resume, progress=options.progress
    )


def _ppo_load(name: str, scenario: str, checkpoint: str) -> Policy:
    from baselines.ppo.policy import load_policy

    return load_policy(name, scenario, checkpoint)


def _ppo_train(
    name: str, scenario: str, budget: Budget, seed: int, out_dir: pathlib.Path, options: TrainOptions
) -> pathlib.Path:
    from baselines.ppo import config, train

    cfg = config.budget_config(budget.name, budget.env_steps, name, **options.overrides)
    return train.train(
        name,
        scenario,
        cfg,
        seed,
        out_dir,
        device=options.device,
        resume=options.resume,
        progress=options.progress,
    )


def _hyar_load(scenario: str, checkpoint: str) -> Policy:
    from baselines.hyar.policy import load_policy

    return load_policy(scenario, checkpoint)


def _hyar_train(
    scenario: str, budget: Budget, seed: int, out_dir: pathlib.Path, options: TrainOptions
) -> pathlib.Path:
    from baselines.hyar import config, train

    cfg = config.budget_config(budget.name, budget.env_steps, **options.overrides)
    return train.train(
        scenario, cfg, seed, out_dir, device=options.device, resume=options.resume, progress=options.progress
    )


def _sb3_changes(name: str, checkpoint: str, budget: str) -> dict[str, tuple[Any, Any]]:
    from baselines import sb3_agents
    from baselines.common.budget import checkpoint_config_changes

    registered = sb3_agents.budget_config(name, budget, get_budget(budget).env_steps)
    return checkpoint_config_changes(checkpoint, sb3_agents.POLICY_KIND, registered)


RECORDED_PPO_FIELDS = ("reward", "observation", "train_distribution")
"""PPO config fields a submission records as its ``env`` and ``train_distribution`` (ppo/policy.py):
shown on the board, so free to differ from the registered values."""


def _ppo_changes(name: str, checkpoint: str, budget: str) -> dict[str, tuple[Any, Any]]:
    """The registered config is built with the checkpoint's recorded options, so that the defaults
    an option brings (``reward="rate"``: ``reward_scale`` 1) are the registered ones for it."""
    from baselines.common.budget import config_changes
    from baselines.common.checkpoint import load_checkpoint
    from baselines.ppo import config
    from baselines.ppo.train import POLICY_KIND

    trained = load_checkpoint(checkpoint, (POLICY_KIND,))["config"]
    options = {f: trained[f] for f in RECORDED_PPO_FIELDS if f in trained}
    registered = config.budget_config(budget, get_budget(budget).env_steps, name, **options)
    return config_changes(trained, registered)


def _hyar_changes(checkpoint: str, budget: str) -> dict[str, tuple[Any, Any]]:
    from baselines.common.budget import checkpoint_config_changes
    from baselines.hyar import config
    from baselines.hyar.train import POLICY_KIND

    registered = config.budget_config(budget, get_budget(budget).env_steps)
    return checkpoint_config_changes(checkpoint, POLICY_KIND, registered)


@dataclasses.dataclass(frozen=True)
class Baseline:
    """One baseline: its description, and how to load and train it."""

    description: str
    load: Callable[[str, str], Policy]
    """``load(scenario, checkpoint)``."""
    train: Callable[[str, Budget, int, pathlib.Path, TrainOptions], pathlib.Path]
    config_changes: Callable[[str, str], dict[str, tuple[Any, Any]]]
    """``config_changes(checkpoint, budget)``: ``Competitor.config_changes``."""
    version: str = VERSION
    """The leaderboard row's version (bumped when the algorithm changes)."""


BASELINES: dict[str, Baseline] = {
    "DQN": Baseline(
        "SB3 DQN on Discrete(2m x 3): joint action x time {4, 6, 8} (the paper's adaptation).",
        functools.partial(_sb3_load, "DQN"),
        functools.partial(_sb3_train, "DQN"),
        functools.partial(_sb3_changes, "DQN"),
    ),
    "TD3": Baseline(
        "SB3 TD3 on Box(-1, 1, (2,)): first output discretised into 2m joint actions (the paper's adaptation).",
        functools.partial(_sb3_load, "TD3"),
        functools.partial(_sb3_train, "TD3"),
        functools.partial(_sb3_changes, "TD3"),
    ),
    "PPO-Mask": Baseline(
        "PPO (baselines.ppo) on Discrete(2m x 3): joint action x time {4, 6, 8}, masked categorical (not in the paper).",
        functools.partial(_ppo_load, "PPO-Mask"),
        functools.partial(_ppo_train, "PPO-Mask"),
        functools.partial(_ppo_changes, "PPO-Mask"),
        "2.0",
    ),
    "HPPO": Baseline(
        "HPPO (Fan et al. 2019) on baselines.ppo: masked categorical over 2m + Beta time per action type.",
        functools.partial(_ppo_load, "HPPO"),
        functools.partial(_ppo_train, "HPPO"),
        functools.partial(_ppo_changes, "HPPO"),
        "2.0",
    ),
    "HyAR": Baseline(
        "HyAR (Li et al. 2022): TD3 in a learned latent action space (table + conditional VAE + dynamics).",
        _hyar_load,
        _hyar_train,
        _hyar_changes,
    ),
}
COMPETITOR_NAMES = tuple(BASELINES)


def _baseline(name: str) -> Baseline:
    try:
        return BASELINES[name]
    except KeyError:
        raise UnknownNameError(f"baseline ({name!r}) is not one of {list(BASELINES)}.") from None


def reference_checkpoint(name: str, scenario: str) -> str | None:
    """The shipped policy of ``name`` for ``scenario``, or None when none ships."""
    _baseline(name)  # an unknown name is refused, not looked up as a path
    path = CHECKPOINT_DIR / name / f"{scenario}.pt"
    return str(path) if path.is_file() else None


def make_policy(name: str, scenario: str, checkpoint: str | None) -> Policy:
    """The deterministic policy of ``name`` from ``checkpoint`` (a file written by ``train``)."""
    baseline = _baseline(name)
    if checkpoint is None:
        checkpoint = reference_checkpoint(name, scenario)
        if checkpoint is None:
            raise CheckpointError(
                f"{name} has no reference checkpoint for {scenario!r}; pass a checkpoint (train one with "
                f"`dcmarl train {name} --scenario {scenario} --out DIR`)."
            )
    return baseline.load(scenario, checkpoint)


def train(
    name: str, scenario: str, budget: Any, seed: int, out_dir: str | pathlib.Path, options: TrainOptions
) -> pathlib.Path:
    """Train ``name`` on ``scenario`` for a leaderboard ``Budget``; the best policy's path.

    ``options.device``: ``auto`` runs on CPU (per-step acting with small MLPs is fastest there);
    ``cuda`` is passed to SB3, to HyAR's networks and to the PPO core's. ``options.threads``:
    torch's CPU threads; None (``dcmarl train``'s default) is 1, as these learners' numbers are
    not tested to be the same on several threads.
    """
    from baselines.common.device import set_torch_threads

    baseline = _baseline(name)
    set_torch_threads(1 if options.threads is None else options.threads)
    return baseline.train(scenario, budget, seed, pathlib.Path(out_dir), options)


def competitors() -> list[Competitor]:
    """DQN, TD3, PPO-Mask, HPPO and HyAR, each of knowledge ``none`` (docs/baselines.md)."""
    return [
        Competitor(
            name,
            "learned",
            baseline.version,
            functools.partial(make_policy, name),
            baseline.description,
            train=functools.partial(train, name),
            reference_checkpoint=functools.partial(reference_checkpoint, name),
            knowledge="none",
            config_changes=baseline.config_changes,
        )
        for name, baseline in BASELINES.items()
    ]
