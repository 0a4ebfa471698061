"""An independent MILP of the same problem (HiGHS), used to cross-check the DP on small deployments.

It assumes none of the DP's facts 1-3: every time (arrival, meeting, departure), every wait,
every charge amount and every observation time is an explicit variable, and the charger's
position is tracked stop by stop. Only the rules of SPEC 3 are encoded:

* Route: between consecutive positions of the fixed visiting order (depot, p_1 .. p_n,
  depot) the drone makes up to ``max_stops`` charging stops, chosen by a unit flow through a
  small layered graph (layer r = "r-th stop of this gap", one node per charging point).
* Energy: arrival energy >= 0 after every flight, energy after observing >= 0, after
  charging <= e; charging adds gamma_c per time unit.
* Time: a stop's meeting time is at least the drone's arrival and at least the charger's
  free time plus its travel from the previous meeting point; the charger is free again when
  the charge ends; a stop's wait is explicit.
* Ratio: Dinkelbach's method, each round a MILP max U - lam * t(E), started from GRD-ED's
  ratio (a feasible schedule found without the DP).

Big-M constants are derived, not guessed (docs/optimal.md): a charge lasts at most e/gamma_c;
a wait beyond the charger's longest trip is idle time that no optimum has; between two
meetings the drone is airborne, so at most e / min(gamma_f, gamma_o) time passes.
"""

from __future__ import annotations

import dataclasses
import itertools

import highspy
import numpy as np

from baselines.optimal.dp import SolverError
from baselines.optimal.model import Model
from drone_charger_marl.deployment import Deployment

MILP_GAP = 1e-10
"""Absolute MIP gap on U - lam * t (U <= 1); the Dinkelbach stop test is 1e-9."""


@dataclasses.dataclass(frozen=True)
class MILPResult:
    objective: float
    """u(E) / t(E) of the best schedule found by the MILP rounds."""
    gap: float
    """The last round's optimal value of max U - objective * t (0 certifies)."""
    iterations: int
    stops: int
    """Charging stops of that schedule."""


class HybridMILP:
    """The MILP of one deployment; ``solve(lam)`` maximises U - lam * t(E)."""

    def __init__(self, deployment: Deployment, max_stops: int = 2, time_limit: float = 120.0) -> None:
        if isinstance(max_stops, bool) or not isinstance(max_stops, int) or max_stops < 1:
            raise ValueError(f"max_stops ({max_stops!r}) must be an integer >= 1.")
        self.model = md = Model(deployment)
        n, m = md.n, md.m
        e, gf, go, gc = md.capacity, md.gamma_f, md.gamma_o, md.gamma_c
        td, tc = md.t_drone, md.t_charger
        h = self.h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("mip_rel_gap", 0.0)
        h.setOptionValue("mip_abs_gap", MILP_GAP)
        h.setOptionValue("time_limit", float(time_limit))
        h.setOptionValue("random_seed", 0)
        h.setOptionValue("threads", 1)
        airborne = e / min(gf, go) if go > 0 else e / gf + float(md.tau_max.sum())
        charge_max = e / gc
        wait_max = float(tc.max())
        self.tau = [h.addVariable(float(md.tau_min[i]), float(md.tau_max[i])) for i in range(n)]
        # Events in time order: start, then per gap g: its stop slots, then position g + 1.
        t_out = h.addVariable(0.0, 0.0)  # leaving the depot at time 0, full
        e_out = h.addVariable(e, e)
        charger = [1.0 if c == 0 else 0.0 for c in range(m)]  # one-hot: last meeting point
        free = h.addVariable(0.0, 0.0)  # the charger's free time
        self.flows: list[list[tuple[object, int, int]]] = []
        self.used: list[object] = []
        for g in range(n + 1):
            here = m + g - 1 if g > 0 else 0  # node of position g (the depot at g = 0)
            there = m + g if g < n else 0  # node of position g + 1
            # Layered flow: source (r = 0), slots r = 1..R (one node per charging point), sink.
            nodes = (
                [(0, here)]
                + [(r, c) for r in range(1, max_stops + 1) for c in range(m)]
                + [(max_stops + 1, there)]
            )
            arcs = {}
            for (r1, u), (r2, v) in itertools.product(nodes, nodes):
                # (a second stop at the same point right after the first is the same stop)
                if r2 > r1 and gf * td[u, v] <= e and not (r1 > 0 and r2 <= max_stops and u == v):
                    arcs[(r1, u, r2, v)] = h.addBinary()
            self.flows.append([(x, u, v) for (_, u, _, v), x in arcs.items()])
            for node in nodes:
                out_f = [x for (r1, u, _, _), x in arcs.items() if (r1, u) == node]
                in_f = [x for (_, _, r2, v), x in arcs.items() if (r2, v) == node]
                rhs = 1.0 if node[0] == 0 else (-1.0 if node[0] == max_stops + 1 else 0.0)
                h.addConstr(h.qsum(out_f, 0.0) - h.qsum(in_f, 0.0) == rhs)

            def inflow(r: int, c: int | None = None, arcs: dict = arcs) -> tuple[object, object]:
                """(sum of arc flows, sum of arc flight times) into layer r (node c)."""
                sel = [
                    (x, td[u, v]) for (_, u, r2, v), x in arcs.items() if r2 == r and (c is None or v == c)
                ]
                return h.qsum([x for x, _ in sel], 0.0), h.qsum([x * float(t) for x, t in sel], 0.0)

            for r in range(1, max_stops + 1):
                y = [inflow(r, c)[0] for c in range(m)]
                used, flight = inflow(r)
                self.used.append(used)
                arrive = h.addVariable(0.0)
                e_arr = h.addVariable(0.0, e)
                h.addConstr(arrive == t_out + flight)
                h.addConstr(e_arr == e_out - gf * flight)
                meet = h.addVariable(0.0)
                charge = h.addVariable(0.0, charge_max)
                h.addConstr(meet >= arrive)
                h.addConstr(meet <= arrive + wait_max * used)  # no wait at a skipped slot
                h.addConstr(charge <= charge_max * used)
                # Charger travel from its last meeting point: q = charger[c] AND y[c2].
                travel = []
                for c, c2 in itertools.product(range(m), range(m)):
                    if tc[c, c2] > 0:
                        q = h.addVariable(0.0, 1.0)
                        h.addConstr(q <= y[c2])
                        h.addConstr(q >= charger[c] + y[c2] - 1.0)
                        travel.append(q * float(tc[c, c2]))
                h.addConstr(meet >= free + h.qsum(travel, 0.0))
                new_out = h.addVariable(0.0)
                h.addConstr(new_out == meet + charge)
                new_e = h.addVariable(0.0, e)
                h.addConstr(new_e == e_arr + gc * charge)
                # The charger is free again when the charge ends (at a used slot).
                new_free = h.addVariable(0.0)
                h.addConstr(new_free >= free)
                h.addConstr(new_free <= new_out)
                h.addConstr(new_free >= new_out - airborne * (1.0 - used))
                # Its last meeting point: y at a used slot, carried over at a skipped one.
                new_charger = []
                for c in range(m):
                    carry = h.addVariable(0.0, 1.0)
                    h.addConstr(carry <= charger[c])
                    h.addConstr(carry <= 1.0 - used)
                    h.addConstr(carry >= charger[c] - used)
                    new_charger.append(carry + y[c])
                t_out, e_out, free, charger = new_out, new_e, new_free, new_charger
            _, flight = inflow(max_stops + 1)
            arrive = h.addVariable(0.0)
            h.addConstr(arrive == t_out + flight)
            e_arr = h.addVariable(0.0, e)
            h.addConstr(e_arr == e_out - gf * flight)
            if g < n:
                t_out = h.addVariable(0.0)
                h.addConstr(t_out == arrive + self.tau[g])
                e_out = h.addVariable(0.0, e)
                h.addConstr(e_out == e_arr - go * self.tau[g])
            else:
                self.finish = arrive
        self.utility = h.qsum(self.tau, 0.0) * (1.0 / md.tau_max_sum)

    def solve(self, lam: float) -> tuple[float, float, float, int]:
        """Optimal (U - lam * t, U, t, stops) for ``lam``."""
        h = self.h
        if lam > 0:  # valid cut: a schedule with U - lam t >= 0 has t <= U / lam <= 1 / lam
            h.changeColBounds(self.finish.index, 0.0, 1.0 / lam)
        h.maximize(self.utility - lam * self.finish)
        status = h.getModelStatus()
        if status != highspy.HighsModelStatus.kOptimal:
            raise SolverError(
                f"MILP for {self.model.deployment.id!r} ended with {h.modelStatusToString(status)}."
            )
        tau = np.array(h.vals(self.tau))
        utility = float(tau.sum() / self.model.tau_max_sum)
        finish = float(h.val(self.finish))
        stops = int(round(sum(float(h.val(u)) for u in self.used)))
        return utility - lam * finish, utility, finish, stops


def solve_milp(deployment: Deployment, max_stops: int = 2, start_ratio: float | None = None) -> MILPResult:
    """Dinkelbach's method on the MILP: the optimal objective of ``deployment``.

    Args:
        deployment: the instance (small: n = 10 takes seconds).
        max_stops: charging stops allowed between two consecutive PoIs.
        start_ratio: a feasible schedule's objective to start from; default GRD-ED's.
    """
    if start_ratio is None:
        from baselines.grd_ed import GRDEDPolicy
        from drone_charger_marl.episodes import run_episode

        start_ratio = float(run_episode(GRDEDPolicy(), deployment).metrics["objective"])
    milp = HybridMILP(deployment, max_stops)
    lam, best = start_ratio, (start_ratio, 0)
    for it in range(1, 51):
        value, utility, finish, stops = milp.solve(lam)
        if value <= 1e-9:
            return MILPResult(best[0], max(value, 0.0), it, best[1])
        lam = utility / finish
        best = (lam, stops)
    raise SolverError(f"MILP Dinkelbach for {deployment.id!r} did not converge in 50 rounds.")
