"""Running a competitor on whole splits of the standard set: the submission dict (SPEC 8).

Evaluation looks competitors up in the registry; the referee that checks its output
(``leaderboard.submission``, ``leaderboard.verify``) does not.
"""

from __future__ import annotations

import datetime
from collections.abc import Iterable
from typing import Any

from tqdm.auto import tqdm

from drone_charger_marl.constants import SPEC_VERSION
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.protocol import REFERENCE_BUDGET, Competitor, get_budget
from drone_charger_marl.standard_set import check_scenario, check_split, load_deployments
from leaderboard.competitors import get_competitor
from leaderboard.submission import SUBMISSION_FORMAT


def evaluate(
    name: str | Competitor,
    scenarios: Iterable[str],
    split: str = "test",
    *,
    seed: int = 0,
    checkpoint: str | None = None,
    budget: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run competitor ``name`` on every deployment of each (scenario, split).

    Args:
        name: a registered competitor's name, or a ``Competitor`` (e.g. in a sweep worker,
            where a plugin or test competitor may not be registered).
        scenarios: scenario names; each is played on its whole ``split``.
        split: ``"test"`` for the leaderboard (``"train"`` is for development).
        seed: seed of every episode's ``env.reset`` (and recorded as the training seed).
        checkpoint: learned competitors: checkpoint path, ``{scenario}`` is filled in;
            ``None`` uses the reference checkpoint shipped with the competitor.
        budget: name of the training budget the checkpoint was trained with; for a learned
            competitor run from its shipped reference checkpoints (``checkpoint=None``) it
            defaults to ``REFERENCE_BUDGET``, the budget those are trained at.
        progress: show a tqdm bar per scenario.

    A competitor of knowledge ``"none"`` is run observation-only: its policy's ``reset`` gets an
    ``ObservationOnlyEnv``, and reading the simulator or the deployment raises ``KnowledgeError``.

    Returns:
        The SPEC 8 submission dict (with the v1.1 field ``knowledge``).
    """
    competitor = name if isinstance(name, Competitor) else get_competitor(name)
    name = competitor.name
    check_split(split)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ConfigError(f"seed ({seed!r}) must be an integer.")
    if budget is None and checkpoint is None and competitor.is_learned:
        budget = REFERENCE_BUDGET
    if budget is not None:
        get_budget(budget)
    scenarios = [check_scenario(s) for s in scenarios]
    if not scenarios:
        raise ConfigError("scenarios (empty) must name at least one scenario.")
    checkpoints = {s: competitor.resolve_checkpoint(s, checkpoint) for s in scenarios}
    results = []
    for scenario in scenarios:
        policy = competitor.make_policy(scenario, checkpoints[scenario])
        deployments = load_deployments(scenario, split)
        episodes = [
            run_episode(policy, d, seed=seed, observation_only=competitor.observation_only).to_dict()
            for d in tqdm(deployments, desc=f"{name} {scenario}/{split}", disable=not progress, leave=False)
        ]
        results.append(
            {"scenario": scenario, "split": split, "checkpoint": checkpoints[scenario], "episodes": episodes}
        )
    return {
        "format": SUBMISSION_FORMAT,
        "spec": SPEC_VERSION,
        "competitor": competitor.name,
        "version": competitor.version,
        "kind": competitor.kind,
        "knowledge": competitor.knowledge,
        "budget": budget,
        "seed": seed,
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "results": results,
    }
