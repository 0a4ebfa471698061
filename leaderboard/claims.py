"""The paper's "Result Analysis" claims as measurable statements with a verdict each.

Every claim reads the stored test episodes of one reproduction (one budget) and returns what
we measured, the 95% CIs behind it and one of ``holds`` / ``does not hold`` / ``inconclusive``.
The vocabulary of the verdicts is ``DEFINITIONS`` (printed in the report).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from drone_charger_marl.constants import SCENARIOS
from leaderboard import scores
from leaderboard.ranking import RowKey, strata_of

DEFINITIONS = """\
- a competitor *learns* on a scenario when the lower end of the 95% CI of its mean
  objective / optimum is >= ``LEARNS_AT`` (0.1), and *fails* there when the upper end is
  below it; a CI across the line is neither;
- A *beats* B on a scenario when the 95% CI of mean objective(A) - mean objective(B) is above
  0, *loses* when it is below 0, else it is a *tie* (a hierarchical bootstrap: deployments
  resampled, and each competitor's seeds resampled within them);
- "most" scenarios is at least 5 of the 8, "almost all" at least 7; a count claim holds once
  enough scenarios say so, and does not hold when even the undecided and unmeasured ones
  could not make up the count;
- time claims (completion, observing, waiting, flight) compare means, point estimates without
  CIs, among the paper's four (HaDMC, its ablations, GRD) that completed at least 10 test
  deployments of a scenario, on the deployments all of those completed; a scenario without two
  such competitors (one of them the claim's) is not compared, and counts as unmeasured.

A claim about a competitor that was not run is ``inconclusive``. An ablation claim compares two
sides that must differ in the ablated part only: when their versions, budgets or training
configs (read from the cells' ``config.json``) differ in anything else, or a side's config is
unknown, its verdict is ``inconclusive (confounded)`` and the measured column names the difference.
"""

LEARNS_AT = 0.1
"""The fraction of the optimum a policy must reach to count as having learned something."""
MOST, ALMOST_ALL = 5, 7
MIN_COMPLETED = 10
"""Time claims compare competitors on at least this many deployments that all of them completed."""
HOLDS, FAILS, UNSURE = "holds", "does not hold", "inconclusive"
CONFOUNDED = "inconclusive (confounded)"
"""The verdict of a comparison whose two sides differ in more than the claim's variable."""
PAPER_FOUR = ("HaDMC", "HaDMC-AAE", "HaDMC-ML", "GRD")
"""The competitors the paper compares on objective, completion time and time assignment."""

Cells = dict[RowKey, dict[tuple[int, str], dict[str, Any]]]


@dataclasses.dataclass(frozen=True)
class Claim:
    text: str
    """The paper's claim, close to its own words."""
    measured: str
    """What we measured, with CIs, in one line of Markdown."""
    verdict: str


class Evidence:
    """Per-competitor (seeds x deployments) matrices of the stored episodes, by scenario."""

    def __init__(
        self,
        cells: Cells,
        optimum: Callable[[str], float | None],
        *,
        n_boot: int,
        seed: int,
        configs: Mapping[str, Sequence[dict[str, Any]]] | None = None,
    ) -> None:
        self.by_name = {key[0]: c for key, c in cells.items()}
        self.keys = {key[0]: key for key in cells}
        self.optimum = optimum
        self.n_boot = n_boot
        self.seed = seed
        self.configs = configs

    def confounds(self, a: str, b: str, variable: str) -> list[str]:
        """How ``a`` and ``b`` differ beyond ``variable`` (their training config field): version,
        budget, training (distribution and env options), and every other config field whose values
        differ (or an unknown config)."""
        (_, va, ba, ta), (_, vb, bb, tb) = self.keys[a], self.keys[b]
        out = [f"version {va} vs {vb}"] if va != vb else []
        out += [f"budget {ba} vs {bb}"] if ba != bb else []
        out += [f"training {ta or '-'} vs {tb or '-'}"] if ta != tb else []
        if self.configs is None:
            return out
        ca, cb = self.configs.get(a) or [], self.configs.get(b) or []
        for name, c in ((a, ca), (b, cb)):
            if not c:
                out.append(f"{name}'s training config is unknown")
        if not (ca and cb):
            return out
        fields = sorted(({k for c in ca for k in c} | {k for c in cb for k in c}) - {variable})
        for k in fields:
            values_a = sorted({json.dumps(c.get(k), sort_keys=True) for c in ca})
            values_b = sorted({json.dumps(c.get(k), sort_keys=True) for c in cb})
            if values_a != values_b:
                out.append(f"{k} {'/'.join(values_a)} vs {'/'.join(values_b)}")
        return out

    def has(self, *names: str) -> bool:
        return all(n in self.by_name for n in names)

    def scenarios(self, *names: str) -> list[str]:
        """The scenarios every one of ``names`` was evaluated on."""
        sets = [{e["scenario"] for e in self.by_name[n].values()} for n in names if n in self.by_name]
        if len(sets) < len(names):
            return []
        return [s for s in SCENARIOS if all(s in x for x in sets)]

    def matrix(self, name: str, value: Callable[[dict[str, Any]], float | None]) -> dict[str, np.ndarray]:
        return strata_of(self.by_name[name], value)

    def normalised(self, name: str) -> dict[str, np.ndarray]:
        def ratio(e: dict[str, Any]) -> float | None:
            opt = self.optimum(e["deployment_id"])
            return None if not opt else e["objective"] / opt

        return self.matrix(name, ratio)

    def mean_ci(self, m: np.ndarray) -> tuple[float, float, float]:
        """Mean of a (seeds x deployments) matrix with its 95% stratified bootstrap CI."""
        iv, _ = scores.stratified_bootstrap({"": m}, n_boot=self.n_boot, seed=self.seed)
        return iv.point, iv.low, iv.high

    def difference_ci(
        self, a: str, b: str, scenario: str, value: str = "objective"
    ) -> tuple[float, float, float]:
        """mean(a) - mean(b) over their common deployments of ``scenario``, with a 95% CI."""
        ma, da = self._by_deployment(a, scenario, value)
        mb, db = self._by_deployment(b, scenario, value)
        common = sorted(set(da) & set(db))
        ia, ib = [da.index(x) for x in common], [db.index(x) for x in common]
        ma, mb = ma[:, ia], mb[:, ib]
        rng = np.random.default_rng(self.seed)
        cols = rng.integers(0, len(common), size=(self.n_boot, len(common)))
        ra = rng.integers(0, ma.shape[0], size=(self.n_boot, ma.shape[0]))
        rb = rng.integers(0, mb.shape[0], size=(self.n_boot, mb.shape[0]))
        boot = ma[ra[:, :, None], cols[:, None, :]].mean(axis=(1, 2)) - mb[
            rb[:, :, None], cols[:, None, :]
        ].mean(axis=(1, 2))
        lo, hi = np.percentile(boot, [2.5, 97.5])
        return float(ma.mean() - mb.mean()), float(lo), float(hi)

    def _by_deployment(self, name: str, scenario: str, value: str) -> tuple[np.ndarray, list[str]]:
        cells = {k: e for k, e in self.by_name[name].items() if e["scenario"] == scenario}
        seeds = sorted({s for s, _ in cells})
        dids = sorted({d for _, d in cells if all((s, d) in cells for s in seeds)})
        return np.array([[cells[(s, d)][value] for d in dids] for s in seeds], dtype=np.float64), dids

    def learns(self, name: str) -> dict[str, tuple[str, tuple[float, float, float]]]:
        """scenario -> ("learns" | "fails" | "unclear", mean-normalised CI)."""
        out = {}
        for s, m in self.normalised(name).items():
            ci = self.mean_ci(m)
            out[s] = ("learns" if ci[1] >= LEARNS_AT else "fails" if ci[2] < LEARNS_AT else "unclear", ci)
        return out

    def compare(self, a: str, b: str) -> dict[str, tuple[str, tuple[float, float, float]]]:
        """scenario -> ("beats" | "loses" | "tie", difference CI) of a against b on objective."""
        out = {}
        for s in self.scenarios(a, b):
            ci = self.difference_ci(a, b, s)
            out[s] = ("beats" if ci[1] > 0 else "loses" if ci[2] < 0 else "tie", ci)
        return out

    def solved(self, name: str, scenario: str) -> set[str]:
        """Deployments of ``scenario`` that ``name`` completed in every seed it was run with."""
        by_dep: dict[str, list[bool]] = {}
        for e in self.by_name[name].values():
            if e["scenario"] == scenario:
                by_dep.setdefault(e["deployment_id"], []).append(bool(e["success"]))
        return {d for d, ok in by_dep.items() if all(ok)}

    def mean_on(self, name: str, deployments: set[str], field: str) -> float:
        """Mean ``field`` of ``name``'s episodes on ``deployments`` (over seeds and deployments)."""
        return float(
            np.mean([e[field] for e in self.by_name[name].values() if e["deployment_id"] in deployments])
        )


def _ci(ci: tuple[float, float, float], digits: int = 3) -> str:
    return f"{ci[0]:.{digits}f} [{ci[1]:.{digits}f}, {ci[2]:.{digits}f}]"


def _missing(text: str, names: Sequence[str]) -> Claim:
    return Claim(text, f"not run: {', '.join(names)}", UNSURE)


def _count_verdict(positive: int, undecided: int, measured: int, need: int) -> str:
    """HOLDS once ``need`` scenarios say so; FAILS when even every undecided or unmeasured one could
    not bring the count to ``need``; otherwise INCONCLUSIVE."""
    if positive >= need:
        return HOLDS
    if positive + undecided + (len(SCENARIOS) - measured) < need:
        return FAILS
    return UNSURE


def _fails_claim(ev: Evidence, name: str, text: str, need: int) -> Claim:
    """``name`` fails (reaches under LEARNS_AT of the optimum) on at least ``need`` scenarios."""
    if not ev.has(name):
        return _missing(text, [name])
    res = ev.learns(name)
    fails = [s for s, (v, _) in res.items() if v == "fails"]
    learns = [s for s, (v, _) in res.items() if v == "learns"]
    detail = "; ".join(f"{s} {_ci(ci)}" for s, (_, ci) in res.items())
    measured = f"fails on {len(fails)}/{len(res)} ({detail} of the optimum)"
    return Claim(
        text, measured, _count_verdict(len(fails), len(res) - len(fails) - len(learns), len(res), need)
    )


def _hyar_claim(ev: Evidence) -> Claim:
    text = "HyAR converges poorly in almost all scenarios and learns only with 40 PoIs (SA4, SR4)"
    if not ev.has("HyAR"):
        return _missing(text, ["HyAR"])
    res = ev.learns("HyAR")
    big = [s for s in res if s in ("SA4", "SR4")]
    small = [s for s in res if s not in big]
    learns_big = [s for s in big if res[s][0] == "learns"]
    fails_small = [s for s in small if res[s][0] == "fails"]
    detail = "; ".join(f"{s} {_ci(ci)}" for s, (_, ci) in res.items())
    measured = (
        f"learns on {len(learns_big)}/{len(big)} of SA4/SR4, fails on {len(fails_small)}/{len(small)} "
        f"of the others ({detail})"
    )
    if len(big) == 2 and len(learns_big) == 2 and len(fails_small) == len(small):
        verdict = HOLDS
    elif any(res[s][0] == "fails" for s in big) or any(res[s][0] == "learns" for s in small):
        verdict = FAILS
    else:
        verdict = UNSURE
    return Claim(text, measured, verdict)


def _confounded(ev: Evidence, a: str, b: str, variable: str | None, text: str) -> Claim | None:
    """The claim's verdict when ``a`` and ``b`` differ beyond ``variable``; None when they do not
    (or when the claim compares whole methods, ``variable`` None)."""
    diff = ev.confounds(a, b, variable) if variable is not None else []
    if not diff:
        return None
    return Claim(text, f"{a} and {b} differ beyond {variable}: {'; '.join(diff)}", CONFOUNDED)


def _beats_claim(
    ev: Evidence, a: str, b: str, text: str, need: int = MOST, variable: str | None = None
) -> Claim:
    """``a`` beats ``b`` on at least ``need`` scenarios; ``variable``: the one config field an
    ablation pair may differ in (None: two different methods)."""
    if not ev.has(a, b):
        return _missing(text, [n for n in (a, b) if not ev.has(n)])
    confounded = _confounded(ev, a, b, variable, text)
    if confounded is not None:
        return confounded
    res = ev.compare(a, b)
    wins = [s for s, (v, _) in res.items() if v == "beats"]
    losses = [s for s, (v, _) in res.items() if v == "loses"]
    detail = "; ".join(f"{s} {_ci(ci, 6)}" for s, (_, ci) in res.items())
    measured = (
        f"{a} beats {b} on {len(wins)}/{len(res)}, loses on {len(losses)} (objective difference {detail})"
    )
    ties = len(res) - len(wins) - len(losses)
    return Claim(text, measured, _count_verdict(len(wins), ties, len(res), need))


def _ml_claim(ev: Evidence) -> Claim:
    text = "HaDMC-ML performs better than HaDMC only on SA1 and SA3"
    if not ev.has("HaDMC", "HaDMC-ML"):
        return _missing(text, [n for n in ("HaDMC", "HaDMC-ML") if not ev.has(n)])
    confounded = _confounded(ev, "HaDMC-ML", "HaDMC", "variant", text)
    if confounded is not None:
        return confounded
    res = ev.compare("HaDMC-ML", "HaDMC")
    wins = {s for s, (v, _) in res.items() if v == "beats"}
    detail = "; ".join(f"{s} {_ci(ci, 6)}" for s, (_, ci) in res.items())
    measured = f"HaDMC-ML beats HaDMC on {sorted(wins) or 'none'} (objective difference {detail})"
    expected = {"SA1", "SA3"} & set(res)
    if wins == expected and expected:
        verdict = HOLDS
    elif wins - expected or any(res[s][0] == "loses" for s in expected):
        verdict = FAILS
    else:
        verdict = UNSURE
    return Claim(text, measured, verdict)


def _extreme_claim(ev: Evidence, name: str, field: str, largest: bool, text: str, need: int) -> Claim:
    """``name`` has the largest (or smallest) mean ``field`` of the paper's four on >= need scenarios.

    Times exist only for completed episodes, so a scenario compares the competitors that completed
    at least ``MIN_COMPLETED`` of its deployments, on the deployments all of them completed (same
    deployments, no selection bias); with fewer than ``MIN_COMPLETED`` such, or without ``name``
    among them, the scenario is not compared.
    """
    present = [n for n in PAPER_FOUR if ev.has(n)]
    if name not in present or len(present) < 2:
        return _missing(text, [n for n in PAPER_FOUR if not ev.has(n)])
    hits, parts, compared = 0, [], 0
    for s in ev.scenarios(*present):
        solved = {n: ev.solved(n, s) for n in present}
        able = [n for n in present if len(solved[n]) >= MIN_COMPLETED]
        common = set.intersection(*(solved[n] for n in able)) if able else set()
        if name not in able or len(able) < 2 or len(common) < MIN_COMPLETED:
            continue
        vals = {n: ev.mean_on(n, common, field) for n in able}
        compared += 1
        pick = (max if largest else min)(vals, key=lambda n: vals[n])
        hits += pick == name
        parts.append(f"{s} {pick} ({len(common)} deployments, {', '.join(able)})")
    word = "largest" if largest else "smallest"
    measured = (
        f"{name} is {word} on {hits}/{compared} compared scenarios (the {word} per scenario: "
        f"{'; '.join(parts) or 'none'}; a scenario is compared when {name} and another of "
        f"{', '.join(present)} completed >= {MIN_COMPLETED} of the same deployments)"
    )
    return Claim(text, measured, _count_verdict(hits, 0, compared, need))


def evaluate_claims(
    cells: Cells,
    optimum: Callable[[str], float | None],
    *,
    n_boot: int = 2000,
    seed: int = 0,
    configs: Mapping[str, Sequence[dict[str, Any]]] | None = None,
) -> list[Claim]:
    """Every claim of the paper's "Result Analysis", measured on ``cells`` (one budget).

    ``configs``: competitor -> the training configs of its cells, which the ablation claims check
    (None: not checked, only versions and budgets are)."""
    ev = Evidence(cells, optimum, n_boot=n_boot, seed=seed, configs=configs)
    return [
        _fails_claim(ev, "DQN", "DQN almost fails in all scenarios", ALMOST_ALL),
        _fails_claim(ev, "TD3", "TD3 does not converge (fails in almost all scenarios)", ALMOST_ALL),
        _fails_claim(ev, "HPPO", "HPPO does not converge in most scenarios", MOST),
        _hyar_claim(ev),
        _beats_claim(ev, "HaDMC", "GRD", "HaDMC beats GRD on objective in most scenarios"),
        _beats_claim(ev, "HaDMC-AAE", "GRD", "HaDMC-AAE beats GRD on objective in most scenarios"),
        _beats_claim(ev, "HaDMC-ML", "GRD", "HaDMC-ML beats GRD on objective in most scenarios"),
        _beats_claim(
            ev,
            "HaDMC",
            "HaDMC-AAE",
            "HaDMC-AAE does not perform as well as HaDMC in most scenarios",
            variable="variant",
        ),
        _ml_claim(ev),
        _extreme_claim(ev, "GRD", "total_time", True, "GRD almost always takes the longest time", ALMOST_ALL),
        _extreme_claim(
            ev,
            "HaDMC",
            "total_time",
            False,
            "HaDMC completes tasks in the shortest time in most scenarios",
            MOST,
        ),
        _extreme_claim(ev, "GRD", "observing_time", True, "GRD always spends the longest time observing", 8),
        _extreme_claim(ev, "GRD", "waiting_time", True, "GRD waits the most (drone and charger)", ALMOST_ALL),
        _extreme_claim(
            ev,
            "HaDMC",
            "waiting_time",
            False,
            "HaDMC waits less than the other three in most scenarios",
            MOST,
        ),
        _extreme_claim(
            ev, "HaDMC", "flight_time", False, "HaDMC flies less than the other three in most scenarios", MOST
        ),
    ]
