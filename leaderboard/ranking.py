"""From stored episodes to leaderboard rows: group, deduplicate, score, rank.

A row is one (competitor, version, budget, training): learned submissions trained on another
distribution or with other env options (``verify.training_label``) are another row. Its cells are (seed, deployment); when two
accepted submissions cover the same cell, the later one counts (a resubmission replaces,
it never double-counts). Oracles (they read the whole deployment) are shown but not ranked.
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from drone_charger_marl.constants import SCENARIOS
from drone_charger_marl.protocol import KNOWLEDGE
from leaderboard import scores
from leaderboard.verify import REPLAYED, RERUN

RowKey = tuple[str, str, str | None, str | None]
"""(competitor, version, budget, training)."""
TIME_PARTS = ("flight_time", "observing_time", "charging_time", "waiting_time")
BASELINE = "GRD"
"""Probability of improvement is reported over this competitor."""


@dataclasses.dataclass(frozen=True)
class LeaderboardRow:
    rank: int | None
    """1 = best; None for oracles (an upper bound, not a competitor)."""
    competitor: str
    version: str
    kind: str
    knowledge: str | None
    """The declared knowledge class (``KNOWLEDGE``); the most knowing one among the row's counted
    submissions; None when one of them was stored before SPEC v1.1 (undeclared)."""
    budget: str | None
    seeds: tuple[int, ...]
    scenarios: tuple[str, ...]
    episodes: int
    normalised: scores.Interval | None
    """Mean of objective / optimum with its 95% stratified bootstrap CI; None without optima."""
    iqm: scores.Interval | None
    normalised_coverage: int
    """Episodes whose deployment has a known optimum (the normalised score's support)."""
    mean_objective: float
    objective_by_scenario: dict[str, float]
    success_rate: float
    completion_time: float | None
    """Mean t(E) over successful episodes (failures have no completion time)."""
    time_split: dict[str, float | None]
    charging_stops: float
    improvement_over_grd: float | None
    verified: bool
    date: str
    verification: str = REPLAYED
    """``RERUN`` ("replayed + re-run") when every counted episode's submission was re-run, else
    ``REPLAYED``: every trace replayed through the simulator (docs/protocol.md, "Verification")."""
    training: str | None = None
    """``verify.training_label``: training distribution and env options (None: not learned)."""

    @property
    def is_oracle(self) -> bool:
        return self.kind == "oracle"

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["seeds"] = list(self.seeds)
        d["scenarios"] = list(self.scenarios)
        return d


def group_cells(episodes: Iterable[dict[str, Any]]) -> dict[RowKey, dict[tuple[int, str], dict[str, Any]]]:
    """row key -> (seed, deployment id) -> the latest stored episode of that cell."""
    rows: dict[RowKey, dict[tuple[int, str], dict[str, Any]]] = defaultdict(dict)
    for e in sorted(episodes, key=lambda e: e["submission_id"]):
        key = (e["competitor"], e["version"], e["budget"], e.get("training"))
        rows[key][(e["seed"], e["deployment_id"])] = e
    return dict(rows)


def _split_by_verification(
    grouped: dict[RowKey, dict[tuple[int, str], dict[str, Any]]],
) -> list[tuple[RowKey, dict[tuple[int, str], dict[str, Any]]]]:
    """Each row's cells, cut in two where some were re-run from their checkpoints and some only
    replayed: a file that was only replayed (say, someone's traces under a registered name) then
    gets a row of its own and never changes the score of the re-run row beside it."""
    out = []
    for key, cells in grouped.items():
        parts: dict[str, dict[tuple[int, str], dict[str, Any]]] = defaultdict(dict)
        for cell, e in cells.items():
            parts[RERUN if e.get("verification") == RERUN else REPLAYED][cell] = e
        out.extend((key, parts[v]) for v in (RERUN, REPLAYED) if v in parts)
    return out


def strata_of(
    cells: dict[tuple[int, str], dict[str, Any]], value: Callable[[dict[str, Any]], float | None]
) -> dict[str, np.ndarray]:
    """scenario -> (seeds, deployments) matrix of ``value(episode)``; deployments where the
    value is None (e.g. no known optimum) and seeds missing a deployment are left out."""
    by_scenario: dict[str, dict[str, dict[int, float]]] = defaultdict(lambda: defaultdict(dict))
    for (seed, did), e in cells.items():
        v = value(e)
        if v is not None:
            by_scenario[e["scenario"]][did][seed] = v
    out = {}
    for scenario, deps in by_scenario.items():
        seeds = sorted(set.intersection(*(set(s) for s in deps.values())))
        dids = sorted(d for d in deps if all(s in deps[d] for s in seeds))
        if seeds and dids:
            out[scenario] = np.array([[deps[d][s] for d in dids] for s in seeds])
    return out


def build_rows(
    episodes: Iterable[dict[str, Any]],
    optimum: Callable[[str], float] | None,
    *,
    n_boot: int = scores.DEFAULT_BOOTSTRAP,
    seed: int = 0,
) -> list[LeaderboardRow]:
    """Score and rank every (competitor, version, budget, training) of the stored episodes (a
    re-run and a replayed-only part of one are two rows).

    Ranked by normalised score when optima are known for every row, else by mean objective.
    """
    grouped = group_cells(episodes)
    optima: dict[str, float | None] = {}

    def normalised(e: dict[str, Any]) -> float | None:
        did = e["deployment_id"]
        if did not in optima:
            optima[did] = scores.known_optimum(optimum, did)
        opt = optima[did]
        return None if opt is None else e["objective"] / opt

    baseline = {k: v for k, v in grouped.items() if k[0] == BASELINE}
    base_cells = max(baseline.items(), key=lambda kv: (len(kv[1]), kv[0][1]))[1] if baseline else None
    rows = []
    for (name, version, budget, training), cells in _split_by_verification(grouped):
        eps = list(cells.values())
        norm = strata_of(cells, normalised)
        n_cov = sum(m.size for m in norm.values())
        norm_ci, iqm_ci = (
            scores.stratified_bootstrap(norm, n_boot=n_boot, seed=seed) if norm else (None, None)
        )
        obj = strata_of(cells, lambda e: e["objective"])
        ok = [e for e in eps if e["success"]]
        p_imp = None
        if base_cells is not None and name != BASELINE:
            p_imp = scores.probability_of_improvement(_by_deployment(cells), _by_deployment(base_cells))
        rows.append(
            LeaderboardRow(
                rank=None,
                competitor=name,
                version=version,
                kind=eps[0]["kind"],
                knowledge=row_knowledge(eps),
                budget=budget,
                seeds=tuple(sorted({s for s, _ in cells})),
                scenarios=tuple(s for s in SCENARIOS if s in obj),
                episodes=len(eps),
                normalised=norm_ci,
                iqm=iqm_ci,
                normalised_coverage=n_cov,
                mean_objective=scores.mean_score(obj),
                objective_by_scenario={s: float(np.mean(obj[s])) for s in SCENARIOS if s in obj},
                success_rate=len(ok) / len(eps),
                completion_time=float(np.mean([e["total_time"] for e in ok])) if ok else None,
                time_split={p: (float(np.mean([e[p] for e in ok])) if ok else None) for p in TIME_PARTS},
                charging_stops=float(np.mean([e["charging_stops"] for e in eps])),
                improvement_over_grd=p_imp,
                verified=all(bool(e["verified"]) for e in eps),
                date=max(e["submitted_at"] for e in eps),
                verification=RERUN if eps[0].get("verification") == RERUN else REPLAYED,
                training=training,
            )
        )
    use_norm = bool(rows) and all(r.normalised is not None for r in rows)

    def key(r: LeaderboardRow) -> tuple[float, float, str]:
        main = r.normalised.point if (use_norm and r.normalised is not None) else r.mean_objective
        return (-main, -r.mean_objective, r.competitor)

    rows.sort(key=key)
    ranked, rank = [], 0
    for r in rows:
        if r.is_oracle:
            ranked.append(r)
        else:
            rank += 1
            ranked.append(dataclasses.replace(r, rank=rank))
    return ranked


def row_knowledge(episodes: Iterable[dict[str, Any]]) -> str | None:
    """The knowledge a row shows: the most knowing declared class among its episodes' submissions
    (``KNOWLEDGE`` is ordered least to most), None if any of them declared none."""
    declared = [e.get("knowledge") for e in episodes]
    if not declared or any(k not in KNOWLEDGE for k in declared):
        return None
    return max(declared, key=KNOWLEDGE.index)


def _by_deployment(cells: dict[tuple[int, str], dict[str, Any]]) -> dict[str, list[float]]:
    out: dict[str, list[float]] = defaultdict(list)
    for (_, did), e in sorted(cells.items()):
        out[did].append(e["objective"])
    return dict(out)


def ranked_by_normalised(rows: list[LeaderboardRow]) -> bool:
    """Whether ``build_rows`` ranked by normalised score (optima known for every row)."""
    return bool(rows) and all(r.normalised is not None for r in rows)
