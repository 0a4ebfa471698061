"""Dinkelbach's method on an exact longest-path dynamic programme over legs.

States are (PoIs done, charging point where drone and charger part); a transition is one
leg (``model.Leg``). For a fixed ratio ``lam`` the value of a schedule, U - lam * t, is a
sum over its legs (docs/optimal.md, facts 1-2), so the best schedule for ``lam`` is a
longest path. Each leg's observation time is chosen exactly for ``lam``: the leg's value is
concave and piecewise linear in it, with its kink where the charger's wait vanishes.
Dinkelbach updates ``lam = U / t`` until max(U - lam * t) is 0, which certifies ``lam``.

Everything that does not depend on ``lam`` (every feasible leg, its flight, its observation
range, the charger's slack) is built once as flat numpy arrays, grouped by the layer and
charging point the leg ends at, so one DP pass is a gather plus a segmented max per layer.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from baselines.optimal.model import Leg, Model
from drone_charger_marl.errors import DroneChargerError

MAX_ITERATIONS = 100
"""Dinkelbach converges superlinearly; this bound only guards against a bug."""
GAP_TOLERANCE = 1e-12
"""Stop when max(U - lam * t) <= this (U is at most 1, so this is far below any score digit)."""


class SolverError(DroneChargerError, ValueError):
    """The solver cannot certify an optimum for this deployment (the message says why)."""


@dataclasses.dataclass(frozen=True)
class DPResult:
    """The certified optimum of one deployment, as legs."""

    legs: tuple[Leg, ...]
    ratio: float
    """u(E) / t(E) of ``legs`` by the leg formula (the replayed value is checked against it)."""
    utility: float
    total_time: float
    gap: float
    """max over all schedules of U - ratio * t: 0 up to rounding certifies optimality."""
    iterations: int
    """Number of DP passes (Dinkelbach rounds)."""


class LegGraph:
    """Every feasible leg of a deployment, in flat arrays sorted by (end layer, end point)."""

    def __init__(self, model: Model) -> None:
        self.model = md = model
        n, m, e = md.n, md.m, md.capacity
        gf, go = md.gamma_f, md.gamma_o
        td, tc = md.t_drone, md.t_charger
        to_poi = td[:m, m:]  # (m, n): t(c, p_a)
        from_poi = td[m:, :m]  # (n, m): t(p_b, c')
        near_to = to_poi.min(axis=0)
        near_from = from_poi.min(axis=1)
        parts: list[tuple[np.ndarray, ...]] = []
        for a in range(n):
            for b in range(a, n):
                omin = md.min_prefix[b + 1] - md.min_prefix[a]
                path = md.poi_path(a, b + 1)
                if gf * (near_to[a] + path + near_from[b]) + go * omin > e:
                    break  # longer legs through a are infeasible too
                omax = md.max_prefix[b + 1] - md.max_prefix[a]
                flight = to_poi[:, a][:, None] + path + from_poi[b][None, :]
                hi = self._observe_cap(flight, omax)
                src, dst = np.nonzero(hi >= omin)
                f = flight[src, dst]
                parts.append((np.full(src.size, b + 1), dst, np.full(src.size, a), src, f,
                              tc[src, dst] - f, np.full(src.size, omin), hi[src, dst]))
        cols = [np.concatenate([p[k] for p in parts]) if parts else np.zeros(0) for k in range(8)]
        order = np.lexsort((cols[1], cols[0]))
        layer, end, src_layer, src_cp, flight, slack, omin, ohi = (c[order] for c in cols)
        self.end_layer = layer.astype(np.int64)
        self.end_cp = end.astype(np.int64)
        self.src_layer = src_layer.astype(np.int64)
        self.src_cp = src_cp.astype(np.int64)
        self.src_flat = self.src_layer * m + self.src_cp
        self.flight, self.slack, self.omin, self.ohi = flight, slack, omin, ohi
        bounds = np.searchsorted(self.end_layer, np.arange(n + 2))
        self.layer_bounds = bounds
        """Legs ending at layer j are [layer_bounds[j], layer_bounds[j + 1])."""
        self.segments: list[tuple[np.ndarray, np.ndarray]] = []
        for j in range(n + 1):
            lo, hi_ = bounds[j], bounds[j + 1]
            cps = self.end_cp[lo:hi_]
            starts = np.flatnonzero(np.r_[True, cps[1:] != cps[:-1]]) if cps.size else np.zeros(0, np.int64)
            self.segments.append((starts, cps[starts]))
        # Last legs home: from (a, c) over PoIs a .. n-1 (none when a == n) to the depot.
        fin = []
        for a in range(n, -1, -1):
            omin = md.min_prefix[n] - md.min_prefix[a]
            omax = md.max_prefix[n] - md.max_prefix[a]
            if a == n:
                flight = td[:m, 0].copy()
            else:
                flight = to_poi[:, a] + md.poi_path(a, n) + td[m + n - 1, 0]
            hi = self._observe_cap(flight, omax)
            cps = np.flatnonzero(hi >= omin)
            if a < n and gf * (near_to[a] + md.poi_path(a, n) + td[m + n - 1, 0]) + go * omin > e:
                break
            fin.append((np.full(cps.size, a), cps, flight[cps], np.full(cps.size, omin), hi[cps]))
        self.fin_layer, self.fin_cp, self.fin_flight, self.fin_omin, self.fin_ohi = (
            np.concatenate([f[k] for f in fin]) for k in range(5)
        )
        self.fin_layer = self.fin_layer.astype(np.int64)
        self.fin_cp = self.fin_cp.astype(np.int64)
        self._hops(model)

    def _observe_cap(self, flight: np.ndarray, omax: float) -> np.ndarray:
        """Most observation time a leg of this flight can hold (-inf when it cannot fly)."""
        md = self.model
        left = md.capacity - md.gamma_f * flight
        if md.gamma_o > 0:
            return np.minimum(omax, left / md.gamma_o)
        return np.where(left >= 0, omax, -np.inf)

    def _hops(self, md: Model) -> None:
        """Cheapest chains of back-to-back stops between charging points (Floyd-Warshall)."""
        m = md.m
        t = md.t_drone[:m, :m]
        g = md.gamma_f / md.gamma_c
        cost = np.where(md.gamma_f * t <= md.capacity, (1 + g) * t + np.maximum(0.0, md.t_charger - t), np.inf)
        np.fill_diagonal(cost, 0.0)
        nxt = np.tile(np.arange(m), (m, 1))
        for k in range(m):
            via = cost[:, k][:, None] + cost[k][None, :]
            better = via < cost
            cost = np.where(better, via, cost)
            nxt = np.where(better, nxt[:, k][:, None], nxt)
        self.hop_cost = cost
        """(m, m) time of the cheapest hop chain c -> c' (0 on the diagonal, inf if none)."""
        self.hop_next = nxt
        """hop_next[c, c']: the first stop after c on that chain."""
        self.hop_ok = np.isfinite(cost)

    def hop_chain(self, c: int, c2: int) -> list[int]:
        """Charging points visited after ``c`` on the cheapest chain to ``c2`` (``c2`` last)."""
        chain = []
        while c != c2:
            c = int(self.hop_next[c, c2])
            chain.append(c)
        return chain

    @property
    def size(self) -> int:
        return int(self.flight.size)


def _choose_observation(
    lam: float, model: Model, flight: np.ndarray, slack: np.ndarray | None, omin: np.ndarray, ohi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per leg, the exact best observation time for ``lam`` and the leg's time-with-charging.

    Leg time (docs/optimal.md): (1 + g) F + (1 + k) O + max(0, slack - O), g = gf/gc,
    k = go/gc, slack = charger travel - F. U - lam * t has slope alpha = 1/S - lam (1 + k)
    in O where the drone does not wait and beta = 1/S - lam k where it does.
    """
    g = model.gamma_f / model.gamma_c
    k = model.gamma_o / model.gamma_c
    inv_s = 1.0 / model.tau_max_sum
    alpha = inv_s - lam * (1 + k)
    beta = inv_s - lam * k
    if alpha > 0:
        obs = ohi
    elif beta <= 0 or slack is None:
        obs = omin
    else:
        obs = np.clip(slack, omin, ohi)
    time = (1 + g) * flight + (1 + k) * obs
    if slack is not None:
        time = time + np.maximum(0.0, slack - obs)
    return obs, time


class DinkelbachDP:
    """The parametric longest path for one deployment, reused across Dinkelbach rounds."""

    def __init__(self, model: Model) -> None:
        self.model = model
        self.graph = LegGraph(model)

    def longest_path(self, lam: float) -> tuple[float, list[Leg]]:
        """max over schedules of U - lam * t (leg formula) and a schedule that attains it."""
        md, gr = self.model, self.graph
        n, m = md.n, md.m
        inv_s = 1.0 / md.tau_max_sum
        obs, time = _choose_observation(lam, md, gr.flight, gr.slack, gr.omin, gr.ohi)
        w = obs * inv_s - lam * time
        hop = np.where(gr.hop_ok, -lam * np.where(gr.hop_ok, gr.hop_cost, 0.0), -np.inf)
        pre = np.full((n + 1, m), -np.inf)
        val = np.full((n + 1, m), -np.inf)
        pre[0, 0] = 0.0
        val[0] = (pre[0][:, None] + hop).max(axis=0)
        flat = val.reshape(-1)
        for j in range(1, n + 1):
            lo, hi = gr.layer_bounds[j], gr.layer_bounds[j + 1]
            if hi > lo:
                starts, cps = gr.segments[j]
                cand = flat[gr.src_flat[lo:hi]] + w[lo:hi]
                pre[j, cps] = np.maximum.reduceat(cand, starts)
            val[j] = (pre[j][:, None] + hop).max(axis=0)
        fobs, ftime = _choose_observation(lam, md, gr.fin_flight, None, gr.fin_omin, gr.fin_ohi)
        fw = fobs * inv_s - lam * ftime
        fin = val[gr.fin_layer, gr.fin_cp] + fw
        best = int(np.argmax(fin))
        value = float(fin[best]) + lam * md.capacity / md.gamma_c
        if not np.isfinite(value):
            raise SolverError(f"deployment {md.deployment.id!r} has no feasible schedule.")
        legs = [Leg(int(gr.fin_cp[best]), int(gr.fin_layer[best]), n, None, float(fobs[best]))]
        layer, cp = int(gr.fin_layer[best]), int(gr.fin_cp[best])
        while True:
            column = np.where(gr.hop_ok[:, cp], pre[layer] + hop[:, cp], -np.inf)
            origin = cp if column[cp] == val[layer, cp] else int(np.argmax(column))
            if origin != cp:
                stops = [origin, *gr.hop_chain(origin, cp)]
                legs.extend(Leg(s, layer, layer, t, 0.0) for s, t in reversed(list(zip(stops[:-1], stops[1:]))))
            cp = origin
            if layer == 0:
                break
            lo, hi = gr.layer_bounds[layer], gr.layer_bounds[layer + 1]
            idx = np.flatnonzero(gr.end_cp[lo:hi] == cp) + lo
            cand = flat[gr.src_flat[idx]] + w[idx]
            k = int(idx[int(np.argmax(cand))])
            legs.append(Leg(int(gr.src_cp[k]), int(gr.src_layer[k]), layer, cp, float(obs[k])))
            layer, cp = int(gr.src_layer[k]), int(gr.src_cp[k])
        legs.reverse()
        return value, legs


def schedule_totals(model: Model, legs: list[Leg] | tuple[Leg, ...]) -> tuple[float, float]:
    """(u(E), t(E)) of a leg schedule with early dispatch and just-in-time charging."""
    utility = sum(leg.observe for leg in legs) / model.tau_max_sum
    moving = sum(model.leg_flight(leg) + leg.observe + model.leg_wait(leg) for leg in legs)
    energy = sum(model.leg_energy(leg) for leg in legs)
    return utility, moving + max(0.0, energy - model.capacity) / model.gamma_c


def solve_legs(model: Model) -> DPResult:
    """Certified optimal legs of ``model``'s deployment (Dinkelbach from lam = 0)."""
    md = model
    direct = Leg(0, 0, md.n, None, float(md.min_prefix[-1]))
    if md.leg_energy(direct) < md.capacity:
        raise SolverError(
            f"deployment {md.deployment.id!r}: the whole tour fits in one battery "
            f"({md.leg_energy(direct):.3f} < {md.capacity}); the leg DP needs every schedule to "
            "use at least one full battery (docs/optimal.md); use baselines.optimal.milp for it."
        )
    dp = DinkelbachDP(md)
    lam = 0.0
    for it in range(1, MAX_ITERATIONS + 1):
        value, legs = dp.longest_path(lam)
        utility, total = schedule_totals(md, legs)
        if value <= GAP_TOLERANCE and it > 1:
            return DPResult(tuple(best_legs), lam, best_u, best_t, max(value, 0.0), it)
        best_legs, best_u, best_t = legs, utility, total
        lam = utility / total
    raise SolverError(f"deployment {md.deployment.id!r}: Dinkelbach did not converge in {MAX_ITERATIONS} rounds.")
