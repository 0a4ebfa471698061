"""GRD-ED: GRD's route, re-timed so the charger leaves for each rendezvous right after a charge.

GRD (SPEC 6) keeps the charger where it is while the drone observes and sends it only in
the stage the drone flies to charge, so the drone often waits for the charger's whole trip.
GRD's decisions depend on the drone's position, energy and progress only, never on clocks,
so the route (every observation time, every charging point, every full charge) can be
planned first. GRD-ED then plays the same drone actions and, in every stage, sends the
charger to the charging point of the *next* rendezvous (early dispatch). The charger
leaves each meeting point together with the drone and can only arrive earlier, so the
drone never waits longer than under GRD: GRD-ED's objective is at least GRD's on every
deployment, with the same utility, route and charging stops. Deterministic.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from baselines.grd import grd_decision, grd_stage
from drone_charger_marl.env import CHARGER, DRONE, DroneChargerParallelEnv
from drone_charger_marl.simulator import Simulator


def grd_route(sim: Simulator) -> tuple[list[tuple[int, float, int, float]], bool]:
    """GRD's stage actions (a, tau, c_k, tau~) on a fresh run of ``sim``; and whether GRD gave up."""
    sim.reset()
    route: list[tuple[int, float, int, float]] = []
    while not sim.finished:
        decision = grd_decision(sim)
        if decision is None:
            return route, True
        step = grd_stage(sim, decision)
        route.append(step)
        sim.step(*step)
    return route, False


def early_dispatch(route: list[tuple[int, float, int, float]]) -> list[tuple[int, float, int, float]]:
    """The same stages with the charger sent, in every stage, to the next rendezvous point."""
    out = list(route)
    target: int | None = None
    for k in range(len(route) - 1, -1, -1):
        a, tau, ck, tau_c = route[k]
        if a == 0:
            target = ck
        elif target is not None:
            out[k] = (a, tau, target, tau_c)
    return out


def early_dispatch_decision(sim: Simulator) -> tuple[int, int, bool] | None:
    """GRD-ED's move from the state ``sim`` is in, whatever led there: GRD's decision, with the
    charger sent, while the drone observes, to the point of GRD's next rendezvous from here.

    GRD's decisions ignore the clocks, so that point is found by playing GRD ahead on a copy.
    On a fresh episode this plays exactly ``GRDEDPolicy``'s stages; it also acts from states
    that GRD would never reach (a learner's demonstrations start from such states).
    """
    decision = grd_decision(sim)
    if decision is None or decision[0] == 0:
        return decision
    ahead = copy.deepcopy(sim)
    while not ahead.finished:
        step = grd_decision(ahead)
        if step is None:
            break
        if step[0] == 0:
            return (1, step[1], False)
        ahead.step(*grd_stage(ahead, step))
    return decision  # no charge ahead: the charger stays, as in ``early_dispatch``


class GRDEDPolicy:
    """GRD-ED on the live env: plans GRD's route at reset, then plays it with early dispatch."""

    name = "GRD-ED"

    def __init__(self) -> None:
        self._plan: list[tuple[int, float, int, float]] = []
        self._gives_up = False
        self._next = 0

    def reset(self, env: DroneChargerParallelEnv) -> None:
        route, self._gives_up = grd_route(Simulator(env.deployment))
        self._plan = early_dispatch(route)
        self._next = 0

    def act(self, observations: Any, infos: Any) -> dict[str, Any] | None:
        if self._next >= len(self._plan):
            return None  # GRD gave up here (SPEC 6 rule 4): so does GRD-ED
        a, tau, ck, tau_c = self._plan[self._next]
        self._next += 1
        return {DRONE: (a, np.array([tau])), CHARGER: (ck, np.array([tau_c]))}
