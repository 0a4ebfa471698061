"""SPEC 2's feasibility test of a deployment, apart from the generator so that ``deployment``
can use it without an import cycle."""

from __future__ import annotations

import numpy as np

from drone_charger_marl import constants as C
from drone_charger_marl.params import PhysicalParams


def is_feasible_layout(
    poi_xy: np.ndarray, tau_min: np.ndarray, cp_xy: np.ndarray, params: PhysicalParams
) -> bool:
    """Whether some schedule observes every PoI (``poi_xy`` in visiting order) for ``tau_min``
    without depleting the battery, with the charging points ``cp_xy`` (the depot first).

    The drone may hop through any chain of charging points and is fully recharged at each
    (the charger can always be there in time). Exact: more energy is never worse, so it
    suffices to track the most energy the drone can have after each PoI.
    """
    p = params
    cap = p.capacity
    rate = p.gamma_f / p.drone_speed  # energy per distance unit
    cp = np.asarray(cp_xy, dtype=float)
    m = len(cp)
    # Charging points joined by a hop a full battery can fly: connected components.
    hop = np.linalg.norm(cp[:, None, :] - cp[None, :, :], axis=-1) * rate <= cap + C.ENERGY_EPS
    comp = -np.ones(m, dtype=int)
    for s in range(m):
        if comp[s] >= 0:
            continue
        comp[s] = s
        stack = [s]
        while stack:
            u = stack.pop()
            for v in np.nonzero(hop[u] & (comp < 0))[0]:
                comp[v] = s
                stack.append(int(v))

    def reachable_components(pos: np.ndarray, energy: float) -> set[int]:
        need = np.linalg.norm(cp - pos, axis=1) * rate
        return {int(comp[k]) for k in np.nonzero(need <= energy + C.ENERGY_EPS)[0]}

    pos = cp[0]
    energy = cap  # at the depot, full; the depot is charging point 0
    comps = {int(comp[0])}
    targets = [(poi_xy[i], float(tau_min[i])) for i in range(len(poi_xy))] + [(cp[0], 0.0)]
    for target, tau in targets:
        best = energy - np.linalg.norm(target - pos) * rate - p.gamma_o * tau
        members = np.isin(comp, sorted(comps))
        if members.any():
            from_cp = cap - np.linalg.norm(cp[members] - target, axis=1).min() * rate - p.gamma_o * tau
            best = max(best, from_cp)
        if best < -C.ENERGY_EPS:
            return False
        pos, energy = target, max(best, 0.0)
        comps = reachable_components(pos, energy)
    return True
