"""A learner-side reward for the ratio objective u(E) / t(E): Dinkelbach's parametric form.

The objective is a ratio, so no per-stage reward sums to it. Dinkelbach's method (the one the
exact solver uses, docs/optimal.md) replaces max u / t by max u - lam t for a reference rate lam:
whenever a schedule has u - lam t > 0 its ratio beats lam, and u - lam t is a sum over stages.
With lam the objective of a reference schedule on the same deployment, each stage is rewarded
with the utility it gained less lam times the time it took, and an episode's return is positive
exactly when its schedule beats the reference there.

A failed (or truncated, when stored as a failure) episode scores 0 on the objective; its last
stage takes back the utility gathered so far and costs ``FAILURE_COST`` more, so its return is
-lam t - FAILURE_COST: below every success that takes less than 1 + FAILURE_COST times the
reference's time (u <= 1).
"""

from __future__ import annotations

from collections.abc import Callable

from baselines.grd_ed import grd_route
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.simulator import Simulator

FAILURE_COST = 3.0
"""Utility units a failure costs beyond losing what was gathered (the utility of a whole
schedule is at most 1)."""


def grd_objective(deployment: Deployment) -> float:
    """GRD's objective on ``deployment`` (0 where GRD gives up or fails)."""
    sim = Simulator(deployment)
    _, gave_up = grd_route(sim)
    return 0.0 if gave_up else sim.objective


REFERENCES: dict[str, Callable[[Deployment], float]] = {"GRD": grd_objective}
"""The reference schedules a rate can be read from, by name."""

_rates: dict[tuple[str, str], float] = {}


def reference_rate(name: str, deployment: Deployment) -> float:
    """The reference's objective on ``deployment`` (computed once per deployment and process)."""
    key = (name, deployment.id)
    if key not in _rates:
        _rates[key] = REFERENCES[name](deployment)
    return _rates[key]


def rate_stage_reward(
    rate: float, utility_gained: float, time_taken: float, utility_so_far: float, failed: bool
) -> float:
    """Dinkelbach's stage reward: utility gained less ``rate`` times the time taken; on a failure,
    less the utility gathered before it (``utility_so_far``) and ``FAILURE_COST``."""
    reward = utility_gained - rate * time_taken
    if failed:
        reward -= utility_so_far + utility_gained + FAILURE_COST
    return reward
