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


@dataclasses.dataclass(frozen=True)
class LayerLegs:
    """The feasible legs ending at one layer, grouped by end point (flat arrays, one entry a leg)."""

    src_flat: np.ndarray
    """Start state index a * m + c."""
    end_cp: np.ndarray
    flight: np.ndarray
    slack: np.ndarray
    """Charger travel time minus drone flight time."""
    omin: np.ndarray
    ohi: np.ndarray
    """Observation range [omin, ohi] (ohi includes the battery limit)."""
    starts: np.ndarray
    """Offsets of the groups of equal end point (for ``np.maximum.reduceat``)."""
    cps: np.ndarray
    """End point of each group."""

    @classmethod
    def empty(cls) -> LayerLegs:
        z, i = np.zeros(0), np.zeros(0, np.int64)
        return cls(i, i, z, z, z, z, i, i)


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
        order_to = np.argsort(to_poi, axis=0, kind="stable")  # starts sorted by t(c, p_a), per a
        sorted_to = np.take_along_axis(to_poi, order_to, axis=0)
        span = float(sorted_to.max()) + 2.0
        self.layers: list[LayerLegs] = [LayerLegs.empty()]
        """layers[j]: the legs that end at layer j (j PoIs done), sorted by end point."""
        first = 0  # smallest a whose leg a .. j-1 may be feasible
        for j in range(1, n + 1):
            b = j - 1
            while (
                first <= b
                and gf * (near_to[first] + md.poi_path(first, j) + near_from[b])
                + go * (md.min_prefix[j] - md.min_prefix[first])
                > e
            ):
                first += 1
            if first > b:
                self.layers.append(LayerLegs.empty())
                continue
            a = np.arange(first, j)
            omin = md.min_prefix[j] - md.min_prefix[a]
            omax = md.max_prefix[j] - md.max_prefix[a]
            path = md.path_prefix[b] - md.path_prefix[a]
            # Candidates: for each (end c', source a) the starts c with t(c, p_a) under the energy
            # threshold, a prefix of the starts sorted by t(c, p_a). A hair of slack here, the
            # exact energy test below.
            thr = (e - go * omin) / gf - path  # t(c, p_a) + t(p_b, c') may not exceed this
            limit = thr[None, :] - from_poi[b][:, None] + 1e-9  # (m, K)
            # One searchsorted for all columns: column k is shifted by k * span, so the
            # concatenated columns stay sorted (the 1e-9 slack covers the shift's rounding).
            shift = np.arange(a.size) * span
            keys = (sorted_to[:, a] + shift[None, :]).T.reshape(-1)
            queries = np.clip(limit, -1.0, span - 1.0) + shift[None, :]
            counts = np.searchsorted(keys, queries, side="right") - np.arange(a.size)[None, :] * m
            flat_counts = counts.reshape(-1)
            total = int(flat_counts.sum())
            pair = np.repeat(np.arange(flat_counts.size), flat_counts)
            rank = np.arange(total) - np.repeat(np.cumsum(flat_counts) - flat_counts, flat_counts)
            end_cp, col = np.divmod(pair, a.size)
            src_a = a[col]
            src_c = order_to[rank, src_a]
            f = from_poi[b][end_cp] + path[col] + to_poi[src_c, src_a]
            hi = self._observe_cap(f, omax[col])
            ok = hi >= omin[col]
            end_cp, col, src_a, src_c, f, hi = end_cp[ok], col[ok], src_a[ok], src_c[ok], f[ok], hi[ok]
            per_cp = np.bincount(end_cp, minlength=m)
            cps = np.flatnonzero(per_cp)
            starts = np.concatenate([[0], np.cumsum(per_cp[cps])[:-1]]).astype(np.int64)
            self.layers.append(
                LayerLegs(
                    src_flat=src_a * m + src_c,
                    end_cp=end_cp,
                    flight=f,
                    slack=tc[src_c, end_cp] - f,
                    omin=omin[col],
                    ohi=hi,
                    starts=starts,
                    cps=cps,
                )
            )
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
        fin.reverse()  # fewest layers first: among equal values argmax prefers a direct way home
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
        cost = np.where(
            md.gamma_f * t <= md.capacity, (1 + g) * t + np.maximum(0.0, md.t_charger - t), np.inf
        )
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
        """Number of feasible legs that end at a charging point."""
        return sum(int(layer.flight.size) for layer in self.layers)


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
        self._full: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        """Per layer, (observation, leg time) when every leg observes all it can (alpha > 0)."""

    def _layer_choice(self, lam: float, j: int) -> tuple[np.ndarray, np.ndarray]:
        """(observation, U - lam * t) of every leg ending at layer j."""
        md, layer = self.model, self.graph.layers[j]
        inv_s = 1.0 / md.tau_max_sum
        if inv_s - lam * (1 + md.gamma_o / md.gamma_c) > 0:  # the common case: cache it
            if j not in self._full:
                self._full[j] = _choose_observation(lam, md, layer.flight, layer.slack, layer.omin, layer.ohi)
            obs, time = self._full[j]
        else:
            obs, time = _choose_observation(lam, md, layer.flight, layer.slack, layer.omin, layer.ohi)
        return obs, obs * inv_s - lam * time

    def longest_path(self, lam: float) -> tuple[float, list[Leg]]:
        """max over schedules of U - lam * t (leg formula) and a schedule that attains it."""
        md, gr = self.model, self.graph
        n, m = md.n, md.m
        inv_s = 1.0 / md.tau_max_sum
        hop = np.where(gr.hop_ok, -lam * np.where(gr.hop_ok, gr.hop_cost, 0.0), -np.inf)
        pre = np.full((n + 1, m), -np.inf)
        val = np.full((n + 1, m), -np.inf)
        pre[0, 0] = 0.0
        val[0] = (pre[0][:, None] + hop).max(axis=0)
        flat = val.reshape(-1)
        chosen: list[tuple[np.ndarray, np.ndarray]] = [(np.zeros(0), np.zeros(0))]
        for j in range(1, n + 1):
            layer = gr.layers[j]
            obs, w = self._layer_choice(lam, j)
            chosen.append((obs, w))
            if layer.cps.size:
                pre[j, layer.cps] = np.maximum.reduceat(flat[layer.src_flat] + w, layer.starts)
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
                legs.extend(
                    Leg(s, layer, layer, t, 0.0) for s, t in reversed(list(zip(stops[:-1], stops[1:])))
                )
            cp = origin
            if layer == 0:
                break
            legs_in = gr.layers[layer]
            obs, w = chosen[layer]
            idx = np.flatnonzero(legs_in.end_cp == cp)
            k = int(idx[int(np.argmax(flat[legs_in.src_flat[idx]] + w[idx]))])
            src_layer, src_cp = divmod(int(legs_in.src_flat[k]), m)
            legs.append(Leg(src_cp, src_layer, layer, cp, float(obs[k])))
            layer, cp = src_layer, src_cp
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
    best: tuple[list[Leg], float, float] | None = None
    lam = 0.0
    for it in range(1, MAX_ITERATIONS + 1):
        value, legs = dp.longest_path(lam)
        if best is not None and value <= GAP_TOLERANCE:
            best_legs, utility, total = best
            return DPResult(tuple(best_legs), lam, utility, total, max(value, 0.0), it)
        utility, total = schedule_totals(md, legs)
        best = (legs, utility, total)
        lam = utility / total
    raise SolverError(
        f"deployment {md.deployment.id!r}: Dinkelbach did not converge in {MAX_ITERATIONS} rounds."
    )
