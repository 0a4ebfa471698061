"""Independent, from-scratch reading of SPEC v1 sections 1, 3, 4, 5 and 6.

Written from /work/shared/SPEC.md and the paper's reward equations only (before reading the
project's simulator), so that tests/test_independent_spec.py can replay the same action
sequences through this model and through the package and compare them.  It deliberately
uses plain Python floats and no code from ``drone_charger_marl`` except the deployment data.

Readings chosen where SPEC is ambiguous are marked ``READING:``.  Where the project's
documented (docs/environment.md) or silent choice differed from the first reading, the code
was aligned to the project and the comment says so (``ALIGNED (b)`` = documented choice,
``ALIGNED (c)`` = undocumented choice).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

# SPEC 5 reward constants (paper, Table of parameters; xi1 numerator: the equations' 1).
XI1_NUM = 1.0
XI2 = 0.2
XI3 = -20.0
XI4 = 40.0

# ALIGNED (b): SPEC compares energies exactly; docs/environment.md documents that every energy
# comparison allows EPS = 1e-9 (a leg that empties the battery exactly is not failed by
# rounding), and that the energy left is then floored at 0.
EPS = 1e-9


@dataclass
class World:
    poi: list[tuple[float, float]]
    tau_min: list[float]
    tau_max: list[float]
    cp: list[tuple[float, float]]  # cp[0] is the depot
    v_d: float = 25.0
    v_c: float = 10.0
    cap: float = 60.0
    g_f: float = 1.0
    g_o: float = 1.0
    g_c: float = 6.0

    @classmethod
    def from_deployment(cls, d) -> World:
        p = d.params
        return cls(
            poi=[(float(x), float(y)) for x, y in d.poi_xy],
            tau_min=[float(v) for v in d.tau_min],
            tau_max=[float(v) for v in d.tau_max],
            cp=[(float(x), float(y)) for x, y in d.cp_xy],
            v_d=float(p.drone_speed),
            v_c=float(p.charger_speed),
            cap=float(p.capacity),
            g_f=float(p.gamma_f),
            g_o=float(p.gamma_o),
            g_c=float(p.gamma_c),
        )

    @property
    def n(self) -> int:
        return len(self.poi)

    @property
    def m(self) -> int:
        return len(self.cp)

    def t(self, a, b) -> float:  # drone flight time
        return math.hypot(a[0] - b[0], a[1] - b[1]) / self.v_d

    def tc(self, a, b) -> float:  # charger travel time
        return math.hypot(a[0] - b[0], a[1] - b[1]) / self.v_c

    def zeta(self, i: int) -> float:
        return self.tau_max[i] / sum(self.tau_max)

    def nu(self, i: int, tau: float) -> float:
        if tau < self.tau_min[i]:
            return 0.0
        return min(tau / self.tau_max[i], 1.0)


@dataclass
class State:
    xy: tuple[float, float]
    at_cp: int | None  # index of the charging point the drone stands on, None at a PoI
    energy: float
    done: int  # i: PoIs p1..pi observed
    cj: int  # charger's (target) charging point
    T_d: float = 0.0
    T_c: float = 0.0
    stages: int = 0
    taus: list[float] = field(default_factory=list)
    flight: float = 0.0
    observing: float = 0.0
    charging: float = 0.0
    waiting: float = 0.0
    stops: int = 0
    terminated: bool = False
    truncated: bool = False
    success: bool = False


class SpecEnv:
    """One episode on one deployment, from SPEC 3."""

    def __init__(self, world: World, xi1_num: float = XI1_NUM):
        self.w = world
        self.xi1_num = xi1_num
        self.s = State(xy=world.cp[0], at_cp=0, energy=world.cap, done=0, cj=0)
        self.max_stages = 3 * (world.n + 1)

    # -- helpers ---------------------------------------------------------------------------
    def next_target(self, s: State):
        """p_{i+1}, or the depot when i = n."""
        return self.w.poi[s.done] if s.done < self.w.n else self.w.cp[0]

    def utility(self, s: State) -> float:
        return sum(self.w.zeta(i) * self.w.nu(i, tau) for i, tau in enumerate(s.taus))

    def observe_feasible(self, s: State) -> bool:
        w = self.w
        if s.done == w.n:
            return w.g_f * w.t(s.xy, w.cp[0]) <= s.energy + EPS
        # READING: "reach p_{i+1} with enough energy to observe it for tau_min" -> flight +
        # tau_min observation must fit in the current energy (no look-ahead to a charger).
        return w.g_f * w.t(s.xy, w.poi[s.done]) + w.g_o * w.tau_min[s.done] <= s.energy + EPS

    def cp_reachable(self, s: State) -> list[bool]:
        # READING: the drone's own charging point (distance 0) counts as reachable.
        return [self.w.g_f * self.w.t(s.xy, c) <= s.energy + EPS for c in self.w.cp]

    def masks(self) -> tuple[list[int], list[int]]:
        """(drone [charge allowed, observe allowed], charger over c_0..c_{m-1})."""
        s = self.s
        reach = self.cp_reachable(s)
        # READING: "charge allowed" = some charging point is reachable (charger mask non-empty).
        drone = [int(any(reach)), int(self.observe_feasible(s))]
        return drone, [int(r) for r in reach]

    def case_c(self, s: State) -> bool:
        return not self.observe_feasible(s) and not any(self.cp_reachable(s))

    def r_fail(self, s: State) -> float:
        return XI3 * (self.w.n - sum(self.w.nu(i, tau) for i, tau in enumerate(s.taus)))

    def eff(self, s: State) -> float:
        """i * u(E_i) / t(E_i) with t = s.T_d; 0 when t = 0."""
        if s.T_d == 0.0:
            return 0.0
        return s.done * self.utility(s) / s.T_d

    # -- one stage ---------------------------------------------------------------------------
    def step(self, a: int, tau: float, ck: int, tau_c: float) -> dict:
        w, s = self.w, self.s
        assert not (s.terminated or s.truncated)
        a, ck, tau, tau_c = int(a), int(ck), float(tau), float(tau_c)
        s.stages += 1
        e_x, x, cj, T0 = s.energy, s.xy, s.cj, s.T_d
        info = {"case": None, "tau": None, "tau_c": None}
        reward = 0.0
        if a == 1 and s.done == w.n:  # fly home and finish
            f = w.t(x, w.cp[0])
            need = w.g_f * f
            if need > e_x + EPS:  # depletion
                s.terminated = True
                info["case"] = "fail"
                reward = self.r_fail(s)
            else:
                s.energy = max(e_x - need, 0.0)
                s.T_d += f
                s.flight += f
                s.xy, s.at_cp = w.cp[0], 0
                s.terminated = s.success = True
                info["case"] = "D"
                # READING: eq. reward_end's t(E_n) + t(p_n, c0) is the final t(E) (the drone
                # may fly home from a charging point visited after p_n, then it is t(x, c0)).
                reward = XI4 * self.utility(s) / s.T_d
        elif a == 1:
            k = s.done
            tau = min(max(tau, w.tau_min[k]), w.tau_max[k])
            info["tau"] = tau
            p = w.poi[k]
            f = w.t(x, p)
            need = w.g_f * f + w.g_o * tau
            if need > e_x + EPS:
                # READING: depletion = the whole move (flight + observation of the clipped tau)
                # exceeds the energy; nothing of the move is executed, r_fail with i unchanged.
                s.terminated = True
                info["case"] = "fail"
                reward = self.r_fail(s)
            else:
                s.energy = max(e_x - need, 0.0)
                s.T_d += f + tau
                s.flight += f
                s.observing += tau
                s.taus.append(tau)
                s.done += 1
                s.xy, s.at_cp = p, None
                # charger: leaves at max(T_c, stage start), arrives t~(c_j, c_k) later.
                s.T_c = max(s.T_c, T0) + w.tc(w.cp[cj], w.cp[ck])
                s.cj = ck
                info["case"] = "A"
                dt1 = max(1.0, f + w.t(p, w.cp[ck]))
                de1 = w.g_f * dt1
                de1p = de1 + w.g_o * w.tau_max[k]
                xi1 = self.xi1_num / dt1 if (de1p <= e_x and de1 <= w.cap / 2) else 0.0
                # READING: t(x, p_{i+1}) = 0 cannot happen on the standard set; guarded anyway.
                ratio = tau / f if f > 0 else 0.0
                reward = (s.done * self.utility(s) / s.T_d) * (ratio + xi1)
        else:  # a == 0: fly to c_k and charge
            c = w.cp[ck]
            f = w.t(x, c)
            need = w.g_f * f
            if need > e_x + EPS:
                s.terminated = True
                info["case"] = "fail"
                reward = self.r_fail(s)
            else:
                e_k = max(e_x - need, 0.0)
                A_d = T0 + f
                A_c = max(s.T_c, T0) + w.tc(w.cp[cj], c)
                meet = max(A_d, A_c)
                tau_c = min(max(tau_c, 0.0), (w.cap - e_k) / w.g_c)
                info["tau_c"] = tau_c
                s.energy = min(w.cap, e_k + w.g_c * tau_c)
                s.flight += f
                s.waiting += meet - A_d
                s.charging += tau_c
                # READING: every executed charging stage counts as a charging stop (tau~ = 0 too).
                s.stops += 1
                s.T_d = meet + tau_c
                s.T_c = s.T_d
                s.xy, s.at_cp, s.cj = c, ck, ck
                info["case"] = "B"
                de2 = w.g_f * f
                if de2 >= XI2 * e_x:
                    reward = 0.0
                else:
                    nxt = self.next_target(s)
                    dt2 = max(1.0, max(f, w.tc(w.cp[cj], c))) + w.t(c, nxt)
                    # READING: t(E_i) in eq. reward_chg is the drone clock at the end of this
                    # stage (after the charging), like t(E_{i+1}) in reward_obs.
                    reward = self.eff(s) * (w.cap / e_k) * (tau_c / dt2)
        if not s.terminated and self.case_c(s):
            # READING: Case C replaces the stage's reward by r_fail (i = PoIs observed so far,
            # including the one just observed).
            s.terminated = True
            info["case"] = "C"
            reward = self.r_fail(s)
        if not s.terminated and s.stages >= self.max_stages:
            s.truncated = True
        return {"reward": reward, "terminated": s.terminated, "truncated": s.truncated, **info}

    def metrics(self) -> dict:
        s = self.s
        u = self.utility(s)
        return {
            "objective": u / s.T_d if s.success else 0.0,
            "utility": u,
            "total_time": s.T_d,
            "flight_time": s.flight,
            "observing_time": s.observing,
            "charging_time": s.charging,
            "waiting_time": s.waiting,
            "charging_stops": s.stops,
            "success": s.success,
            "failed": s.terminated and not s.success,
            "truncated": s.truncated,
            "stages": s.stages,
        }


# -- SPEC 6: GRD --------------------------------------------------------------------------------
def nearest_cp(w: World, p) -> int:
    """c*(p): nearest charging point, depot included, ties -> lower index."""
    best, bd = 0, math.inf
    for k, c in enumerate(w.cp):
        dd = math.hypot(p[0] - c[0], p[1] - c[1])
        if dd < bd:
            best, bd = k, dd
    return best


def grd_action(env: SpecEnv) -> tuple[int, float, int, float] | None:
    """GRD's (a, tau, c_k, tau~) at the current stage, None when GRD gives up (rule 4)."""
    w, s = env.w, env.s
    FULL = 1e9  # clipped to (e - e_k) / gamma_c -> "charges full"
    # ALIGNED (b): GRD's ">=" energy tests allow the same EPS as the dynamics.
    if s.done == w.n:
        if s.energy + EPS >= w.g_f * w.t(s.xy, w.cp[0]):
            return 1, 0.0, s.cj, 0.0
        cstar = 0
    else:
        p = w.poi[s.done]
        cstar = nearest_cp(w, p)
        tm = w.tau_max[s.done]
        if s.energy + EPS >= w.g_f * w.t(s.xy, p) + w.g_o * tm + w.g_f * w.t(p, w.cp[cstar]):
            return 1, tm, s.cj, 0.0
    if s.energy + EPS >= w.g_f * w.t(s.xy, w.cp[cstar]) and s.at_cp != cstar:
        return 0, 0.0, cstar, FULL
    best, bd = None, math.inf
    for k, c in enumerate(w.cp):
        if k == s.at_cp:
            continue
        dd = w.t(s.xy, c)
        if w.g_f * dd <= s.energy + EPS and dd < bd:
            best, bd = k, dd
    if best is None:
        return None
    return 0, 0.0, best, FULL


def grd_run(world: World) -> tuple[dict, list[tuple[int, float, int, float]]]:
    """Runs GRD on this model; returns (metrics, actions)."""
    env = SpecEnv(world)
    actions = []
    while not (env.s.terminated or env.s.truncated):
        act = grd_action(env)
        if act is None:
            break
        actions.append(act)
        env.step(*act)
    m = env.metrics()
    if not env.s.success:
        m["objective"] = 0.0
    return m, actions
