"""Stage dynamics of SPEC 3-4 on one deployment: the reference simulator.

Pure Python on precomputed travel-time tables (scalar work is faster in floats than in
numpy). The ParallelEnv, the joint view, GRD, the submission replay and the solver's
checks all step this one class, so there is one implementation of the rules.

Nodes: 0..m-1 are the charging points (0 = depot), m..m+n-1 are the PoIs in order.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from drone_charger_marl import constants as C
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.reward import RewardConfig, check_rate, stage_reward

METRIC_KEYS = (
    "objective",
    "utility",
    "total_time",
    "flight_time",
    "observing_time",
    "charging_time",
    "waiting_time",
    "charging_stops",
    "success",
    "failed",
    "truncated",
    "stages",
)


@dataclasses.dataclass
class StageResult:
    """What one stage did: the applied continuous values, the reward and how it ended."""

    reward: float
    case: str
    """"obs", "chg", "end", "fail" (depletion or Case C)."""
    tau: float
    """Applied observation time (0 when the drone did not observe)."""
    charge_time: float
    """Applied charging time tau~ (0 when there was no rendezvous)."""
    terminated: bool
    truncated: bool
    failure: str | None = None
    """"depletion" or "stranded" (Case C) when the task failed."""


def travel_tables(d: Deployment) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(nodes (N, 2), t(x, y) (N, N), t~(c_j, c_k) (m, m)) of ``d``: the one computation of the
    travel times, so the reference and the batched simulator hold the same floats."""
    nodes = np.concatenate([d.cp_xy, d.poi_xy], axis=0)
    dist = np.linalg.norm(nodes[:, None, :] - nodes[None, :, :], axis=-1)
    return nodes, dist / d.params.drone_speed, dist[: d.m, : d.m] / d.params.charger_speed


class Simulator:
    """The state of one episode and its stage transition."""

    def __init__(self, deployment: Deployment, reward: RewardConfig | None = None) -> None:
        self.deployment = d = deployment
        self.reward_cfg = reward if reward is not None else RewardConfig()
        p = d.params
        self.n, self.m = n, _ = d.n, d.m
        nodes, t_drone, t_charger = travel_tables(d)
        self.nodes_xy = nodes
        self.t_drone: list[list[float]] = t_drone.tolist()
        """t(x, y) between any two nodes."""
        self.t_charger: list[list[float]] = t_charger.tolist()
        """t~(c_j, c_k) between charging points."""
        self.t_drone_np = t_drone
        self.tau_min: list[float] = d.tau_min.tolist()
        self.tau_max: list[float] = d.tau_max.tolist()
        self.zeta: list[float] = d.zeta.tolist()
        self.capacity = p.capacity
        self.gamma_f, self.gamma_o, self.gamma_c = p.gamma_f, p.gamma_o, p.gamma_c
        self.max_stages = C.TRUNCATION_FACTOR * (n + 1)
        self.rate = self.reward_cfg.rate
        """rho of the rate reward (utility per time unit); ``set_rate`` changes it between stages."""
        self.reset()

    def set_rate(self, rate: float) -> None:
        """Set rho of the rate reward (a finite number >= 0); it applies from the next stage on."""
        self.rate = check_rate(rate)

    # ----------------------------------------------------------------------------- state
    def reset(self) -> None:
        self.done = 0  # PoIs observed: p_1..p_done
        self.pos = 0  # drone's node
        self.energy = self.capacity
        self.t_d = 0.0  # drone clock, t(E)
        self.cp = 0  # charger's (target) charging point c_j
        self.t_c = 0.0  # charger free time at c_j
        self.stage = 0
        self.utility = 0.0
        self.sum_nu = 0.0
        self.paid = 0.0  # rewards of the episode so far (what a rate-reward failure takes back)
        self.flight_time = self.observing_time = self.charging_time = self.waiting_time = 0.0
        self.charging_stops = 0
        self.success = self.failed = self.truncated = False
        self.failure: str | None = None
        self.tau_assigned = [0.0] * self.n
        self.cp_charge = [0.0] * self.m
        self.drone_path = [0]
        self._reach_key: tuple[int, float] | None = None
        self._reach = np.zeros(self.m, dtype=bool)
        self.charger_path = [0]

    @property
    def finished(self) -> bool:
        return self.success or self.failed or self.truncated

    def next_node(self) -> int:
        """Node of p_{i+1}: the next PoI, or the depot once all are observed."""
        return self.m + self.done if self.done < self.n else 0

    # ----------------------------------------------------------------------------- masks
    def can_observe(self) -> bool:
        """Drone can reach p_{i+1} with energy to observe it for tau_min (or reach home)."""
        nxt = self.next_node()
        need = self.gamma_f * self.t_drone[self.pos][nxt]
        if self.done < self.n:
            need += self.gamma_o * self.tau_min[self.done]
        return need <= self.energy + C.ENERGY_EPS

    def reachable_cps(self) -> np.ndarray:
        """Boolean mask over charging points the drone can reach with its energy now.

        Cached on (position, energy): a stage asks for it in the Case C check and again for
        the infos' masks. Treat the returned array as read-only.
        """
        key = (self.pos, self.energy)
        if key != self._reach_key:
            self._reach_key = key
            self._reach = self.gamma_f * self.t_drone_np[self.pos, : self.m] <= self.energy + C.ENERGY_EPS
        return self._reach

    def drone_mask(self) -> np.ndarray:
        """[charge allowed, observe allowed] (int8, as PettingZoo/SB3 masks are)."""
        return np.array([bool(self.reachable_cps().any()), self.can_observe()], dtype=np.int8)

    # ----------------------------------------------------------------------------- step
    def step(self, a: int, tau: float, ck: int, tau_c: float) -> StageResult:
        """Execute one stage. ``a``/``ck`` must be in range; ``tau``/``tau_c`` finite."""
        if self.finished:
            raise RuntimeError("step() called on a finished episode; call reset() first.")
        n, m, td = self.n, self.m, self.t_drone
        x, e_x, start, j = self.pos, self.energy, self.t_d, self.cp
        cfg = self.reward_cfg
        self.stage += 1
        if a == 1 and self.done < n:
            i = self.done
            target = m + i
            fl = td[x][target]
            lo, hi = self.tau_min[i], self.tau_max[i]
            tau = lo if tau < lo else (hi if tau > hi else tau)
            need = self.gamma_f * fl + self.gamma_o * tau
            if need > e_x + C.ENERGY_EPS:
                return self._fail("depletion", tau, 0.0)
            self.t_c = (self.t_c if self.t_c > start else start) + self.t_charger[j][ck]
            self.cp = ck
            self.charger_path.append(ck)
            self.energy = e_x - need if e_x > need else 0.0
            self.t_d = start + fl + tau
            self.flight_time += fl
            self.observing_time += tau
            nu = 0.0 if tau < lo else min(tau / hi, 1.0)
            gain = self.zeta[i] * nu
            self.sum_nu += nu
            self.utility += gain
            self.tau_assigned[i] = tau
            self.done = i + 1
            self.pos = target
            self.drone_path.append(target)
            reward = stage_reward(
                cfg,
                "obs",
                done=self.done,
                n=n,
                utility=self.utility,
                clock=self.t_d,
                energy_start=e_x,
                capacity=self.capacity,
                gamma_f=self.gamma_f,
                gamma_o=self.gamma_o,
                flight=fl,
                tau=tau,
                lookahead_flight=td[target][ck],
                tau_max_next=hi,
                gain=gain,
                elapsed=self.t_d - start,
                rate=self.rate,
            )
            result = StageResult(reward, "obs", tau, 0.0, False, False)
        elif a == 1:  # all PoIs observed: fly home and finish
            fl = td[x][0]
            need = self.gamma_f * fl
            if need > e_x + C.ENERGY_EPS:
                return self._fail("depletion", 0.0, 0.0)
            self.energy = e_x - need if e_x > need else 0.0
            self.t_d = start + fl
            self.flight_time += fl
            self.pos = 0
            self.drone_path.append(0)
            self.success = True
            reward = stage_reward(
                cfg,
                "end",
                done=n,
                n=n,
                utility=self.utility,
                clock=self.t_d,
                energy_start=e_x,
                capacity=self.capacity,
                success=True,
                elapsed=self.t_d - start,
                rate=self.rate,
            )
            self.paid += reward
            return StageResult(reward, "end", 0.0, 0.0, True, False)
        else:  # rendezvous at c_k
            fl = td[x][ck]
            need = self.gamma_f * fl
            if need > e_x + C.ENERGY_EPS:
                return self._fail("depletion", 0.0, 0.0)
            arrive_d = start + fl
            ct = self.t_charger[j][ck]
            arrive_c = (self.t_c if self.t_c > start else start) + ct
            meet = arrive_d if arrive_d > arrive_c else arrive_c
            e_k = e_x - need if e_x > need else 0.0
            hi = (self.capacity - e_k) / self.gamma_c
            tau_c = 0.0 if tau_c < 0.0 else (hi if tau_c > hi else tau_c)
            self.energy = min(e_k + self.gamma_c * tau_c, self.capacity)
            self.t_d = self.t_c = meet + tau_c
            self.flight_time += fl
            self.waiting_time += meet - arrive_d
            self.charging_time += tau_c
            self.charging_stops += 1
            self.cp_charge[ck] += tau_c
            self.cp = ck
            self.pos = ck
            self.drone_path.append(ck)
            self.charger_path.append(ck)
            reward = stage_reward(
                cfg,
                "chg",
                done=self.done,
                n=n,
                utility=self.utility,
                clock=self.t_d,
                energy_start=e_x,
                capacity=self.capacity,
                gamma_f=self.gamma_f,
                flight=fl,
                energy_arrival=e_k,
                charge_time=tau_c,
                charger_travel=ct,
                flight_to_next=td[ck][self.next_node()],
                elapsed=self.t_d - start,
                rate=self.rate,
            )
            result = StageResult(reward, "chg", 0.0, tau_c, False, False)
        # Case C: neither the next target nor any charging point is reachable.
        if not self.can_observe() and not self.reachable_cps().any():
            return self._fail("stranded", result.tau, result.charge_time)
        if self.stage >= self.max_stages:
            self.truncated = True
            result.truncated = True
        self.paid += result.reward
        return result

    def _fail(self, why: str, tau: float, charge_time: float) -> StageResult:
        self.failed = True
        self.failure = why
        return StageResult(self.failure_reward(), "fail", tau, charge_time, True, False, why)

    def failure_reward(self) -> float:
        """The reward a failure would get now (SPEC 5, Case C; 0 with the sparse reward; minus the
        episode's rewards so far and ``rate_failure`` with the rate reward).

        Learners that store a truncation as a failure read it here.
        """
        return stage_reward(
            self.reward_cfg,
            "fail",
            done=self.done,
            n=self.n,
            utility=self.utility,
            clock=self.t_d,
            energy_start=self.energy,
            capacity=self.capacity,
            utility_sum_nu=self.sum_nu,
            paid=self.paid,
        )

    # ----------------------------------------------------------------------------- metrics
    @property
    def objective(self) -> float:
        """u(E) / t(E) on success, else 0 (SPEC 4)."""
        return self.utility / self.t_d if (self.success and self.t_d > 0.0) else 0.0

    def metrics(self) -> dict[str, Any]:
        """End-of-episode metrics (SPEC 4); meaningful at any time."""
        return {
            "objective": self.objective,
            "utility": self.utility,
            "total_time": self.t_d,
            "flight_time": self.flight_time,
            "observing_time": self.observing_time,
            "charging_time": self.charging_time,
            "waiting_time": self.waiting_time,
            "charging_stops": self.charging_stops,
            "success": self.success,
            "failed": self.failed,
            "truncated": self.truncated,
            "stages": self.stage,
        }
