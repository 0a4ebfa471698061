"""A lossless safety shield on the observe action: never observe into a certain failure.

The env's mask allows "observe p_{i+1}" whenever the drone can reach p_{i+1} and hover tau_min
there (SPEC 3). It does not ask whether the drone can go on afterwards, so a learner can fly into
a dead end that fails at the end of the stage (the paper's Case C). This shield forbids exactly
those moves. After observing p_{i+1} the drone flies without charging until it reaches a charging
point (the depot is one); by the triangle inequality the cheapest such continuation flies straight
to the charging point nearest to p_{i+1}, so

    observe p_{i+1} for tau is survivable  <=>  gamma_f (t(x, p) + min_k t(p, c_k)) + gamma_o tau <= e_x.

The shield forbids observing when that fails for tau = tau_min, and caps tau at the largest value
that satisfies it. No schedule that can still succeed is removed: every successful continuation
satisfies the inequality. Flying home once all PoIs are done is left to the env's mask.

Read from the observation (``drone_charger_marl.observation``: normalised positions and energy, the
PoIs' tau_min) and the deployment's physical parameters, which the observation does not carry
(area size, capacity, the tau scale). A learner option (``HaDMCConfig.shield_observe``), not SPEC's.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from drone_charger_marl import constants as C
from drone_charger_marl.observation import CHARGER_SIZE, CP_SIZE, DRONE_SIZE, POI_SIZE
from drone_charger_marl.params import PhysicalParams

MARGIN = 1e-4
"""Tolerance in observation time (energy units at gamma_o = 1) against the float32 rounding of the
observation, whose positions and energy give the spare energy to about 2e-5: observing is forbidden
only when it misses by more than this, and a capped tau stays this much below the estimated limit."""


@dataclasses.dataclass(frozen=True)
class ObserveShield:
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
    def from_params(cls, m: int, params: PhysicalParams) -> ObserveShield:
        return cls(m, float(params.area_size), float(params.capacity), float(max(params.tau_max_choices)))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ObserveShield:
        return cls(int(data["m"]), float(data["area_size"]), float(data["capacity"]), float(data["tau_scale"]))

    def max_observe_time(self, obs: np.ndarray) -> float:
        """Largest survivable observation time of p_{i+1}, as read from ``obs`` (inf once all are done)."""
        m = self.m
        n = (obs.shape[0] - DRONE_SIZE - CHARGER_SIZE - CP_SIZE * m) // POI_SIZE
        done = int(round(float(obs[4]) * n))
        if done >= n:
            return float("inf")
        a = self.area_size
        speed = float(obs[7]) * C.DRONE_SPEED
        gamma_f, gamma_o = float(obs[8]) * C.GAMMA_F, float(obs[9]) * C.GAMMA_O
        here = obs[0:2].astype(np.float64) * a
        target = obs[5:7].astype(np.float64) * a
        cp0 = DRONE_SIZE + CHARGER_SIZE + POI_SIZE * n
        cps = obs[cp0 : cp0 + CP_SIZE * m].reshape(m, CP_SIZE)[:, :2].astype(np.float64) * a
        flight = (np.linalg.norm(target - here) + np.linalg.norm(cps - target, axis=1).min()) / speed
        spare = float(obs[2]) * self.capacity - gamma_f * flight
        if gamma_o == 0.0:  # hovering is free: only the flight has to fit
            return float("inf") if spare >= 0.0 else -float("inf")
        return spare / gamma_o

    def tau_min(self, obs: np.ndarray) -> float:
        n = (obs.shape[0] - DRONE_SIZE - CHARGER_SIZE - CP_SIZE * self.m) // POI_SIZE
        done = min(int(round(float(obs[4]) * n)), n - 1)
        return float(obs[DRONE_SIZE + CHARGER_SIZE + POI_SIZE * done + 2]) * self.tau_scale

    def refine(self, obs: np.ndarray, mask: np.ndarray | None) -> np.ndarray | None:
        """``mask`` without the observe rows (a_dis >= m) when observing cannot be survived.

        If that would leave nothing allowed, ``mask`` is returned unchanged (the env then decides).
        """
        if mask is None or self.max_observe_time(obs) + MARGIN >= self.tau_min(obs):
            return mask
        refined = np.array(mask, copy=True)
        refined[self.m :] = 0
        return refined if refined.any() else mask

    def cap_time(self, obs: np.ndarray, a_dis: int, time: float) -> float:
        """An observation time no longer than the survivable one (never below tau_min)."""
        if a_dis < self.m:
            return time
        return max(min(time, self.max_observe_time(obs) - MARGIN), self.tau_min(obs))
