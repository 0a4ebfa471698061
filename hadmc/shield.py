"""A lossless safety shield: never observe into a certain failure, never charge too little to move on.

The env's mask allows "observe p_{i+1}" whenever the drone can reach p_{i+1} and hover tau_min
there (SPEC 3). It does not ask whether the drone can go on afterwards, so a learner can fly into
a dead end that fails at the end of the stage (the paper's Case C), and it can charge 0 time, which
changes nothing. The shield removes exactly the moves that no successful schedule needs:

- **Observe.** After observing p_{i+1} the drone flies without charging until it reaches a charging
  point (the depot is one); by the triangle inequality the cheapest such continuation flies straight
  to the charging point nearest to p_{i+1}, so observing p_{i+1} for tau can be survived iff
  gamma_f (t(x, p) + min_k t(p, c_k)) + gamma_o tau <= e_x. The shield forbids observing when that
  fails for tau = tau_min, and caps tau at the largest value that satisfies it.
- **Home.** Once every PoI is observed and the drone can reach the depot, flying home is the only
  move left: any charge first flies to c_k and then home, no shorter by the triangle inequality, and
  adds its waiting and charging time to t(E) while u(E) is already fixed.
- **Charge.** After charging at c_k the drone must either observe p_{i+1} (and survive it, as above;
  or fly home once all are done) or fly to another charging point; charging at c_k again is the same
  as charging longer now (the charger is there, the cap on tau~ is the same). So the shield raises
  tau~ to the least charge that makes one of those moves possible (the env still caps it at a full
  battery). A schedule that charges less here has to charge again here before it can move.
- **Memory (optional).** A round trip between charging points with no observation in between is
  never needed: charging longer at the first visit reaches the same place and energy, with the
  charger there, no later. ``Visits`` remembers the charging points the drone has stood at since its
  last observation; given one, the shield also forbids charging at those, and the "least charge"
  above counts only hops to charging points not yet visited.
  The observation alone cannot say where the drone has been, so this part is a memory of the episode.

Every successful schedule keeps its moves, except that a stop on the way home becomes the direct
flight home, never slower (a test replays the certified optimum through it).
Read from the observation (``drone_charger_marl.observation``: normalised positions, energy, the
PoIs' tau_min, gamma_c) and the deployment's physical constants that the observation does not carry
(area size, capacity, the tau scale). A learner option (``HaDMCConfig.shield``), not SPEC's.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from drone_charger_marl import constants as C
from drone_charger_marl.observation import (
    CHARGER_SIZE,
    CP_SIZE,
    DRONE_SIZE,
    POI_SIZE,
    charging_points_start,
    poi_count,
)
from drone_charger_marl.params import PhysicalParams
from hadmc.decoder import charging_point_here

MARGIN = 1e-4
"""Tolerance in energy (observation time at gamma_o = 1) against the float32 rounding of the
observation, whose positions and energy give the spare energy to about 2e-5: observing is forbidden
only when it misses by more than this, a capped tau stays this much below the estimated limit, and a
raised tau~ charges this much more than the estimated need."""


@dataclasses.dataclass(frozen=True)
class _State:
    """What the shield reads from one observation, in the deployment's units."""

    n: int
    done: int
    here: np.ndarray
    energy: float
    target: np.ndarray
    speed: float
    gamma_f: float
    gamma_o: float
    gamma_c: float
    cps: np.ndarray
    tau_min: float
    tau_max: float


class Visits:
    """The charging points the drone has stood at since its last observation, in one episode.

    Fed every observation of the episode in order (``update``; calling it twice with the same one
    changes nothing); it starts over when a PoI is observed or a new episode begins (the clock is 0
    or runs backwards). One instance per stream of episodes: a run's exploring and evaluating
    episodes interleave, so each keeps its own.
    """

    def __init__(self) -> None:
        self.visited: np.ndarray | None = None
        self._done = -1
        self._clock = -1.0

    def update(self, obs: np.ndarray, m: int) -> np.ndarray:
        """Record where ``obs`` puts the drone; returns the visited mask over the m charging points."""
        done, clock = int(round(float(obs[4]) * poi_count(obs.shape[0], m))), float(obs[3])
        if self.visited is None or clock <= 0.0 or clock < self._clock or done != self._done:
            self.visited = np.zeros(m, dtype=bool)
        self._done, self._clock = done, clock
        self.visited |= charging_point_here(obs, m)
        return self.visited.copy()


@dataclasses.dataclass(frozen=True)
class Shield:
    """The physical constants the shield needs besides the observation."""

    m: int
    """Number of charging points (depot included)."""
    area_size: float
    """Positions in the observation are divided by this."""
    capacity: float
    """The observation's energy is divided by this."""
    tau_scale: float
    """The observation's tau_min is divided by this (max of tau_max_choices)."""

    @classmethod
    def from_params(cls, m: int, params: PhysicalParams) -> Shield:
        return cls(m, float(params.area_size), float(params.capacity), float(max(params.tau_max_choices)))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Shield:
        return cls(
            int(data["m"]), float(data["area_size"]), float(data["capacity"]), float(data["tau_scale"])
        )

    def _read(self, obs: np.ndarray) -> _State:
        m, a = self.m, self.area_size
        n = poi_count(obs.shape[0], m)
        done = int(round(float(obs[4]) * n))
        cp0 = charging_points_start(obs.shape[0], m)
        poi = DRONE_SIZE + CHARGER_SIZE + POI_SIZE * min(done, n - 1)
        return _State(
            n=n,
            done=done,
            here=obs[0:2].astype(np.float64) * a,
            energy=float(obs[2]) * self.capacity,
            target=obs[5:7].astype(np.float64) * a,
            speed=float(obs[7]) * C.DRONE_SPEED,
            gamma_f=float(obs[8]) * C.GAMMA_F,
            gamma_o=float(obs[9]) * C.GAMMA_O,
            gamma_c=float(obs[DRONE_SIZE + 5]) * C.GAMMA_C,
            cps=obs[cp0 : cp0 + CP_SIZE * m].reshape(m, CP_SIZE)[:, :2].astype(np.float64) * a,
            tau_min=float(obs[poi + 2]) * self.tau_scale,
            tau_max=float(obs[poi + 3]) * self.tau_scale,
        )

    @staticmethod
    def _onward_energy(s: _State, start: np.ndarray) -> float:
        """Least energy at ``start`` that lets the drone observe p_{i+1} and survive (or fly home)."""
        to_target = np.linalg.norm(s.target - start) / s.speed
        if s.done >= s.n:
            return s.gamma_f * to_target
        then = np.linalg.norm(s.cps - s.target, axis=1).min() / s.speed
        return s.gamma_f * (to_target + then) + s.gamma_o * s.tau_min

    @staticmethod
    def _max_observe_time(s: _State) -> float:
        if s.done >= s.n:
            return float("inf")
        spare = s.energy - (Shield._onward_energy(s, s.here) - s.gamma_o * s.tau_min)
        if s.gamma_o == 0.0:  # hovering is free: only the flight has to fit
            return float("inf") if spare >= 0.0 else -float("inf")
        return spare / s.gamma_o

    def _min_charge_time(self, s: _State, k: int, visited: np.ndarray | None = None) -> float:
        at = s.cps[k]
        arrival = s.energy - s.gamma_f * np.linalg.norm(at - s.here) / s.speed
        hop_to = np.ones(self.m, dtype=bool) if visited is None else ~visited
        hop_to[k] = False
        others = s.cps[hop_to]
        hop = s.gamma_f * np.linalg.norm(others - at, axis=1).min() / s.speed if len(others) else np.inf
        need = min(self._onward_energy(s, at), hop) + MARGIN
        return max(0.0, (need - arrival) / s.gamma_c)

    def max_observe_time(self, obs: np.ndarray) -> float:
        """Largest survivable observation time of p_{i+1}, as read from ``obs`` (inf once all are done)."""
        return self._max_observe_time(self._read(obs))

    def tau_min(self, obs: np.ndarray) -> float:
        return self._read(obs).tau_min

    def min_charge_time(self, obs: np.ndarray, k: int, visited: np.ndarray | None = None) -> float:
        """Least tau~ at c_k after which the drone can observe on or reach another charging point
        (one not in ``visited``, when given)."""
        return self._min_charge_time(self._read(obs), k, visited)

    def refine(
        self,
        obs: np.ndarray,
        mask: np.ndarray | None,
        visited: np.ndarray | None = None,
        defer: bool = False,
    ) -> np.ndarray | None:
        """``mask`` without the observe rows (a_dis >= m) when observing cannot be survived, and
        without the charge rows (a_dis < m) once every PoI is observed and the env allows flying home.

        With ``defer`` (``HaDMCConfig.defer_charging``; not lossless) the charge rows are forbidden
        too while GRD's test passes: the drone can observe p_{i+1} for tau_max and still reach a
        charging point.

        With ``visited`` (``Visits``), the charge rows of those charging points are forbidden too,
        unless that alone would leave nothing allowed. If the rest would leave nothing allowed,
        ``mask`` is returned unchanged (the env then decides).
        """
        if mask is None:
            return mask
        s = self._read(obs)
        refined = np.array(mask, copy=True)
        longest = self._max_observe_time(s)
        if s.done >= s.n:  # all observed: once the env allows flying home, only that is left
            if refined[self.m :].any():
                refined[: self.m] = 0
                return refined
        elif longest + MARGIN < s.tau_min:
            refined[self.m :] = 0
            if not refined.any():
                return mask
        elif defer and longest >= s.tau_max - MARGIN and refined[self.m :].any():
            refined[: self.m] = 0
            return refined
        if visited is not None:
            unvisited = np.array(refined, copy=True)
            unvisited[: self.m][visited] = 0
            if unvisited.any():
                return unvisited
        return refined

    def clamp_time(
        self, obs: np.ndarray, a_dis: int, time: float, visited: np.ndarray | None = None
    ) -> float:
        """tau capped at the survivable one (never below tau_min); tau~ raised to the least useful
        (with ``visited``: the least after which the drone can move on without a round trip)."""
        s = self._read(obs)
        if a_dis < self.m:
            if visited is not None:
                visited = visited.copy()
                visited[a_dis] = True  # charging there makes it visited
            return max(time, self._min_charge_time(s, a_dis, visited))
        return max(min(time, self._max_observe_time(s) - MARGIN), s.tau_min)
