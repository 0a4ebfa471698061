"""Fraction of the optimum reached by the runs stored under some folders, with 95% bootstrap CIs.

Each folder holds ``<scenario>/seed<K>/submission.json`` (what ``dcmarl evaluate ... --out`` wrote for
the test split); every submission is verified by replay. Printed per folder and scenario: the test
objective / optimum over the seeds found (the leaderboard's stratified bootstrap over seeds and
deployments), and the successes per seed. The experiments' runs are labelled with their competitor's
name, so they are summarised here rather than stored on the leaderboard, where they would mix with it.

    python experiments/summary.py runs/frozen runs/reproduce/HaDMC/cpu
    python experiments/summary.py runs/lookbc0/HaDMC --versus GRD

``--versus NAME`` (GRD or GRD-ED) also replays that scheduler on the same deployments and prints,
per scenario over all seeds' episodes, the ratio of the mean objectives, on how many episodes the
runs score higher, and a 95% paired bootstrap interval (2,000 draws, seed 0) of the mean
per-deployment difference. With more than one seed it also prints the leaderboard's own verdict
(``leaderboard.claims``: beats / tie / loses, from a bootstrap that resamples the deployments and the
seeds within them), so that three seeds count as three seeds and not as 150 deployments.
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np

from baselines.grd import GRDPolicy
from baselines.grd_ed import GRDEDPolicy
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.optima import optimal_objective
from drone_charger_marl.standard_set import get_deployment
from leaderboard.claims import Evidence
from leaderboard.scores import stratified_bootstrap
from leaderboard.submission import read_submission
from leaderboard.verify import verify_submission

SCHEDULERS = {"GRD": GRDPolicy, "GRD-ED": GRDEDPolicy}
"""What ``--versus`` compares with."""


def scheduler_objectives(episodes: list, versus: str) -> dict[str, float]:
    """``versus``'s objective on each deployment the episodes were played on."""
    policy = SCHEDULERS[versus]
    ids = sorted({e.deployment_id for e in episodes})
    return {d: run_episode(policy(), get_deployment(d)).metrics["objective"] for d in ids}


def paired(episodes: list, versus: str, theirs_by_id: dict[str, float]) -> str:
    """The runs' episodes against ``versus`` on the same deployments (see the module docstring)."""
    ours = np.array([e.metrics["objective"] for e in episodes])
    theirs = np.array([theirs_by_id[e.deployment_id] for e in episodes])
    diff = ours - theirs
    rng = np.random.default_rng(0)
    draws = diff[rng.integers(0, len(diff), size=(2000, len(diff)))].mean(axis=1)
    low, high = np.percentile(draws, [2.5, 97.5])
    return (
        f"vs {versus}: {ours.mean():.6f} / {theirs.mean():.6f} = {ours.mean() / theirs.mean():.3f}, "
        f"higher on {int((diff > 0).sum())}/{len(diff)}, mean difference {diff.mean():+.6f} "
        f"[{low:+.6f}, {high:+.6f}]"
    )


def verdict(scenario: str, per_seed: dict[int, list], versus: str, theirs_by_id: dict[str, float]) -> str:
    """The leaderboard's own call (``leaderboard.claims``: beats / tie / loses, from a hierarchical
    bootstrap that resamples the deployments and, within them, the runs' seeds), so that seeds
    count as seeds rather than as more deployments."""

    def cell(seed: int, deployment_id: str, objective: float) -> tuple[tuple[int, str], dict]:
        return (seed, deployment_id), {
            "scenario": scenario,
            "objective": objective,
            "deployment_id": deployment_id,
        }

    runs = dict(cell(k, e.deployment_id, e.metrics["objective"]) for k, eps in per_seed.items() for e in eps)
    scheduler = dict(cell(0, d, v) for d, v in theirs_by_id.items())
    evidence = Evidence(
        {("runs", "", None): runs, (versus, "", None): scheduler}, lambda _: None, n_boot=2000, seed=0
    )
    call, (diff, low, high) = evidence.compare("runs", versus)[scenario]
    said = {"beats": "beats", "tie": "ties with", "loses": "loses to"}[call]
    return f"over {len(per_seed)} seeds (leaderboard's bootstrap): {said} {versus}, difference {diff:+.6f} [{low:+.6f}, {high:+.6f}]"


def summarise(folder: pathlib.Path, versus: str | None = None) -> None:
    """Fraction of the optimum per scenario over the seeds stored under ``folder``."""
    for scenario_dir in sorted(p for p in folder.iterdir() if p.is_dir()):
        rows, successes, every, per_seed = [], [], [], {}
        for path in sorted(scenario_dir.glob("seed*/submission.json")):
            episodes = verify_submission(read_submission(path)).episodes
            every.extend(episodes)
            per_seed[int(path.parent.name.removeprefix("seed"))] = episodes
            rows.append([e.metrics["objective"] / optimal_objective(e.deployment_id) for e in episodes])
            successes.append(sum(bool(e.metrics["success"]) for e in episodes))
        if not rows:
            continue
        mean, _ = stratified_bootstrap({scenario_dir.name: np.array(rows)})
        print(
            f"{folder} {scenario_dir.name}: {mean.point:.3f} [{mean.low:.3f}, {mean.high:.3f}] "
            f"over {len(rows)} seeds, successes per seed {successes}"
        )
        if versus is not None:
            theirs = scheduler_objectives(every, versus)
            print(f"    {paired(every, versus, theirs)}")
            if len(per_seed) > 1:
                print(f"    {verdict(scenario_dir.name, per_seed, versus, theirs)}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folders", nargs="+", type=pathlib.Path)
    p.add_argument("--versus", choices=sorted(SCHEDULERS), help="also compare with this scheduler")
    args = p.parse_args()
    for folder in args.folders:
        summarise(folder, args.versus)


if __name__ == "__main__":
    main()
