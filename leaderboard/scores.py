"""Aggregate scores the rliable way: normalised scores, stratified bootstrap confidence
intervals, the interquartile mean (IQM), probability of improvement, performance profiles.

A competitor's results are strata (one per scenario) of (seeds x deployments) score
matrices. The bootstrap resamples, within each stratum independently, deployments and
seeds with replacement, so an interval reflects both the luck of the training seed and the
luck of the test deployments; heuristics with one seed still get the deployment part.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from drone_charger_marl.errors import ConfigError

IQM_TRIM = 0.25
"""Fraction cut from each end for the interquartile mean."""
DEFAULT_BOOTSTRAP = 2000
"""Bootstrap replicates of every interval."""
CONFIDENCE = 0.95

Strata = Mapping[str, np.ndarray]
"""stratum (scenario) -> (seeds, deployments) scores of one competitor."""


def _trim_mean(values: np.ndarray, axis: int | None = None) -> np.ndarray:
    """``scipy.stats.trim_mean`` at ``IQM_TRIM``, imported here: scipy.stats takes about a second
    to import, which the CLI's ``--help`` and the table's format list must not pay."""
    from scipy import stats

    return stats.trim_mean(values, IQM_TRIM, axis=axis)


def optimum_lookup() -> Callable[[str], float] | None:
    """``drone_charger_marl.optima.optimal_objective`` when that module is installed, else None."""
    try:
        from drone_charger_marl.optima import optimal_objective
    except ImportError:
        return None
    return optimal_objective


def known_optimum(lookup: Callable[[str], float] | None, deployment_id: str) -> float | None:
    """The optimum objective of a deployment, or None when it is not known (or not positive)."""
    if lookup is None:
        return None
    try:
        value = float(lookup(deployment_id))
    except (LookupError, ValueError, TypeError):
        return None
    return value if np.isfinite(value) and value > 0.0 else None


def iqm(values: np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50% of the values (robust and efficient)."""
    values = np.asarray(values, dtype=np.float64).ravel()
    if values.size == 0:
        raise ConfigError("iqm of an empty array is undefined.")
    return float(_trim_mean(values))


def _check_strata(strata: Strata) -> None:
    if not strata:
        raise ConfigError("strata (empty) must hold at least one (seeds, deployments) score matrix.")
    for name, m in strata.items():
        if np.ndim(m) != 2 or np.size(m) == 0:
            raise ConfigError(
                f"stratum {name!r} (shape {np.shape(m)}) must be a non-empty (seeds, deployments) matrix."
            )


def mean_score(strata: Strata) -> float:
    """Mean over strata of each stratum's mean (every scenario weighs the same)."""
    _check_strata(strata)
    return float(np.mean([np.mean(m) for m in strata.values()]))


def pooled_iqm(strata: Strata) -> float:
    _check_strata(strata)
    return iqm(np.concatenate([np.ravel(m) for m in strata.values()]))


@dataclasses.dataclass(frozen=True)
class Interval:
    point: float
    low: float
    high: float


def stratified_bootstrap(
    strata: Strata,
    *,
    n_boot: int = DEFAULT_BOOTSTRAP,
    seed: int = 0,
    confidence: float = CONFIDENCE,
) -> tuple[Interval, Interval]:
    """Percentile intervals of the mean score and of the IQM.

    Args:
        strata: scenario -> (seeds, deployments) score matrix.
        n_boot: bootstrap replicates.
        seed: seed of the resampling (same seed, same interval).
        confidence: two-sided coverage, e.g. 0.95.

    Returns:
        (mean interval, IQM interval); each point estimate is on the original data.
    """
    _check_strata(strata)
    if isinstance(n_boot, bool) or not isinstance(n_boot, int) or n_boot < 1:
        raise ConfigError(f"n_boot ({n_boot!r}) must be a positive integer.")
    if not 0.0 < confidence < 1.0:
        raise ConfigError(f"confidence ({confidence!r}) must be in (0, 1).")
    rng = np.random.default_rng(seed)
    means = np.zeros(n_boot)
    pooled = []
    for name in sorted(strata):
        m = np.asarray(strata[name], dtype=np.float64)
        s, d = m.shape
        rows = rng.integers(0, s, size=(n_boot, s))
        cols = rng.integers(0, d, size=(n_boot, d))
        sample = m[rows[:, :, None], cols[:, None, :]].reshape(n_boot, s * d)
        means += sample.mean(axis=1)
        pooled.append(sample)
    means /= len(strata)
    iqms = _trim_mean(np.concatenate(pooled, axis=1), axis=1)
    q = [(1.0 - confidence) / 2.0 * 100.0, (1.0 + confidence) / 2.0 * 100.0]
    lo_m, hi_m = np.percentile(means, q)
    lo_i, hi_i = np.percentile(iqms, q)
    return (
        Interval(mean_score(strata), float(lo_m), float(hi_m)),
        Interval(pooled_iqm(strata), float(lo_i), float(hi_i)),
    )


def probability_of_improvement(
    x: Mapping[str, Sequence[float]], y: Mapping[str, Sequence[float]]
) -> float | None:
    """P(X > Y) over the deployments both ran: for each deployment, the chance that a run
    (seed) of X beats a run of Y, ties counting half (the Mann-Whitney statistic), averaged
    over deployments. None when they share no deployment.

    Args:
        x: deployment id -> scores of X (one per seed).
        y: deployment id -> scores of Y.
    """
    common = sorted(set(x) & set(y))
    if not common:
        return None
    total = 0.0
    for key in common:
        a = np.asarray(x[key], dtype=np.float64)[:, None]
        b = np.asarray(y[key], dtype=np.float64)[None, :]
        total += float(np.mean((a > b) + 0.5 * (a == b)))
    return total / len(common)


def performance_profile(scores: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """Fraction of runs whose score exceeds each threshold (rliable's run-score profile)."""
    scores = np.asarray(scores, dtype=np.float64).ravel()
    return (scores[None, :] > np.asarray(thresholds, dtype=np.float64)[:, None]).mean(axis=1)
