"""GRD, the paper's greedy scheduler, exactly as SPEC 6 defines it (deterministic).

At each stage, with p_k the next PoI (the depot when all are done) and c*(p) the
charging point nearest to p (depot included, ties to the lower index):
1. if the drone can observe p_k for tau_max_k and still reach c*(p_k) (or, at the end,
   reach the depot), it does; the charger stays;
2. else if c*(p_k) is reachable and the drone is not there, both go there and the
   drone is charged full;
3. else the drone flies to the nearest reachable charging point other than where it is;
   the charger goes there and charges it full;
4. else GRD gives up (objective 0).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from drone_charger_marl import constants as C
from drone_charger_marl.env import CHARGER, DRONE, DroneChargerParallelEnv
from drone_charger_marl.simulator import Simulator


def nearest_cp(sim: Simulator, node: int) -> int:
    """c*(node): the nearest charging point, ties to the lower index (argmin is stable)."""
    return int(np.argmin(sim.t_drone_np[node, : sim.m]))


def grd_decision(sim: Simulator) -> tuple[int, int, bool] | None:
    """GRD's move: (a, c_k, charge_full), or None when it gives up (rule 4)."""
    x, e_x, gf = sim.pos, sim.energy, sim.gamma_f
    td = sim.t_drone
    eps = C.ENERGY_EPS
    if sim.done == sim.n:
        if e_x >= gf * td[x][0] - eps:
            return (1, sim.cp, False)
        target = None
    else:
        k = sim.done
        pk = sim.m + k
        target = nearest_cp(sim, pk)
        need = gf * td[x][pk] + sim.gamma_o * sim.tau_max[k] + gf * td[pk][target]
        if e_x >= need - eps:
            return (1, sim.cp, False)
    if target is None:
        target = nearest_cp(sim, 0)  # c*(depot) is the depot itself
    if e_x >= gf * td[x][target] - eps and x != target:
        return (0, target, True)
    order = sorted(range(sim.m), key=lambda c: (td[x][c], c))
    for c in order:
        if c != x and e_x >= gf * td[x][c] - eps:
            return (0, c, True)
    return None


def grd_stage(sim: Simulator, decision: tuple[int, int, bool]) -> tuple[int, float, int, float]:
    """A decision as the stage's actions (a, tau, c_k, tau~): observe for tau_max, charge full."""
    a, ck, full = decision
    if a == 1:
        return (1, sim.tau_max[sim.done] if sim.done < sim.n else 0.0, ck, 0.0)
    e_k = max(sim.energy - sim.gamma_f * sim.t_drone[sim.pos][ck], 0.0)
    return (0, 0.0, ck, (sim.capacity - e_k) / sim.gamma_c if full else 0.0)


class GRDPolicy:
    """GRD as a two-agent policy on the live env (reads the env's state: a heuristic)."""

    name = "GRD"

    def __init__(self) -> None:
        self.sim: Simulator | None = None

    def reset(self, env: DroneChargerParallelEnv) -> None:
        self.sim = env.sim

    def act(self, observations: Any, infos: Any) -> dict[str, Any] | None:
        sim = self.sim
        if sim is None:
            raise RuntimeError("GRDPolicy.act() before reset(env).")
        decision = grd_decision(sim)
        if decision is None:
            return None
        a, tau, ck, tau_c = grd_stage(sim, decision)
        return {DRONE: (a, np.array([tau])), CHARGER: (ck, np.array([tau_c]))}
