"""Writing submissions (SPEC 8): every episode's stage trace plus its metrics."""

from __future__ import annotations

import json
import pathlib
from collections.abc import Iterable
from typing import Any

from tqdm.auto import tqdm

from drone_charger_marl.constants import SPEC_VERSION
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.standard_set import load_deployments
from leaderboard.competitors import get_competitor

SUBMISSION_FORMAT = "drone-charger-marl/submission"


def evaluate(
    name: str,
    scenarios: Iterable[str],
    split: str = "test",
    *,
    seed: int = 0,
    checkpoint: str | None = None,
    budget: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run competitor ``name`` on every deployment of each (scenario, split)."""
    competitor = get_competitor(name)
    results = []
    for scenario in scenarios:
        deployments = load_deployments(scenario, split)
        policy = competitor.make_policy(scenario, checkpoint)
        episodes = [
            run_episode(policy, d, seed=seed).to_dict()
            for d in tqdm(deployments, desc=f"{name} {scenario}/{split}", disable=not progress, leave=False)
        ]
        results.append({"scenario": scenario, "split": split, "episodes": episodes})
    return {
        "format": SUBMISSION_FORMAT,
        "spec": SPEC_VERSION,
        "competitor": competitor.name,
        "version": competitor.version,
        "kind": competitor.kind,
        "budget": budget,
        "seed": seed,
        "checkpoint": checkpoint,
        "results": results,
    }


def write_submission(sub: dict[str, Any], path: str | pathlib.Path) -> None:
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(sub))
    tmp.replace(path)
