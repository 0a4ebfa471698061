"""Fraction of the optimum reached by the runs stored under some folders, with 95% bootstrap CIs.

Each folder holds ``<scenario>/seed<K>/submission.json`` (what ``dcmarl evaluate ... --out`` wrote for
the test split); every submission is verified by replay. Printed per folder and scenario: the test
objective / optimum over the seeds found (the leaderboard's stratified bootstrap over seeds and
deployments), and the successes per seed. The experiments' runs are labelled with their competitor's
name, so they are summarised here rather than stored on the leaderboard, where they would mix with it.

    python experiments/summary.py runs/frozen runs/reproduce/HaDMC/cpu
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np

from drone_charger_marl.optima import optimal_objective
from leaderboard.scores import stratified_bootstrap
from leaderboard.submission import read_submission
from leaderboard.verify import verify_submission


def summarise(folder: pathlib.Path) -> None:
    """Fraction of the optimum per scenario over the seeds stored under ``folder``."""
    for scenario_dir in sorted(p for p in folder.iterdir() if p.is_dir()):
        rows, successes = [], []
        for path in sorted(scenario_dir.glob("seed*/submission.json")):
            episodes = verify_submission(read_submission(path)).episodes
            rows.append([e.metrics["objective"] / optimal_objective(e.deployment_id) for e in episodes])
            successes.append(sum(bool(e.metrics["success"]) for e in episodes))
        if not rows:
            continue
        mean, _ = stratified_bootstrap({scenario_dir.name: np.array(rows)})
        print(
            f"{folder} {scenario_dir.name}: {mean.point:.3f} [{mean.low:.3f}, {mean.high:.3f}] "
            f"over {len(rows)} seeds, successes per seed {successes}"
        )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folders", nargs="+", type=pathlib.Path)
    for folder in p.parse_args().folders:
        summarise(folder)


if __name__ == "__main__":
    main()
