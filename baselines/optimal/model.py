"""The solver's view of a deployment: travel-time tables and per-leg constants.

A *leg* is the drone's trip between two moments when it leaves a charging point together
with the charger (the depot at time 0 counts): from charging point ``start`` it observes
PoIs ``first .. stop - 1`` (possibly none) and ends at charging point ``end``, or flies home
when ``end`` is ``None``. ``docs/optimal.md`` shows that the schedule's time is a sum over
legs, which is what makes the dynamic programme in ``dp.py`` exact.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drone_charger_marl.deployment import Deployment
from drone_charger_marl.simulator import Simulator


@dataclasses.dataclass(frozen=True)
class Leg:
    """One leg of a schedule and the total observation time planned on it."""

    start: int
    """Charging point where the leg begins (drone and charger leave it together)."""
    first: int
    """Index (0-based, visiting order) of the first PoI observed on the leg."""
    stop: int
    """One past the last PoI observed (``stop == first``: a hop between charging points)."""
    end: int | None
    """Charging point of the next rendezvous, or ``None`` for the last leg home."""
    observe: float
    """Total observation time on the leg, time units."""


class Model:
    """Travel times and prefix sums of one deployment, shared by the DP and the schedule builder."""

    def __init__(self, deployment: Deployment) -> None:
        self.deployment = d = deployment
        sim = Simulator(d)
        p = d.params
        self.n, self.m = d.n, d.m
        self.capacity = p.capacity
        self.gamma_f, self.gamma_o, self.gamma_c = p.gamma_f, p.gamma_o, p.gamma_c
        self.t_drone = sim.t_drone_np
        """(m + n, m + n) drone travel times; nodes as in the simulator."""
        self.t_charger = np.array(sim.t_charger)
        """(m, m) charger travel times."""
        self.tau_min = d.tau_min
        self.tau_max = d.tau_max
        self.tau_max_sum = float(d.tau_max.sum())
        """S: u(E) = (sum of observation times) / S while every tau lies in its range."""
        m, n = self.m, self.n
        steps = np.array([self.t_drone[m + k, m + k + 1] for k in range(n - 1)])
        self.path_prefix = np.concatenate([[0.0], np.cumsum(steps)])
        """path_prefix[k]: flight time p_0 -> p_1 -> ... -> p_k (0-based PoIs)."""
        self.min_prefix = np.concatenate([[0.0], np.cumsum(d.tau_min)])
        self.max_prefix = np.concatenate([[0.0], np.cumsum(d.tau_max)])

    def poi_path(self, first: int, stop: int) -> float:
        """Flight time through PoIs first .. stop - 1 (0 for fewer than two)."""
        return float(self.path_prefix[stop - 1] - self.path_prefix[first]) if stop > first else 0.0

    def leg_flight(self, leg: Leg) -> float:
        """Flight time of a leg (charging point -> PoIs -> charging point or depot)."""
        end = 0 if leg.end is None else leg.end
        if leg.stop == leg.first:
            return float(self.t_drone[leg.start, end])
        m = self.m
        return float(
            self.t_drone[leg.start, m + leg.first]
            + self.poi_path(leg.first, leg.stop)
            + self.t_drone[m + leg.stop - 1, end]
        )

    def leg_wait(self, leg: Leg) -> float:
        """Drone's wait at the leg's rendezvous when the charger left with it (fact 1)."""
        if leg.end is None:
            return 0.0
        slack = self.t_charger[leg.start, leg.end] - self.leg_flight(leg) - leg.observe
        return max(0.0, float(slack))

    def leg_energy(self, leg: Leg) -> float:
        """Energy the leg consumes."""
        return self.gamma_f * self.leg_flight(leg) + self.gamma_o * leg.observe
