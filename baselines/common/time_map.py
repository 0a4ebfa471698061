"""The normalised time u in [-1, 1] of a joint action and the time it stands for (SPEC 7).

The meaning of the continuous part depends on a_dis = m a + c_k: an observation time in
[tau_min, max tau_max] when a = 1, a charging time in [0, capacity / gamma_c] when a = 0 (the
same affine ranges as the joint Box adapter). Baselines whose continuous head emits u use this.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drone_charger_marl.params import PhysicalParams


@dataclasses.dataclass(frozen=True)
class TimeMap:
    """Affine maps between u in [-1, 1] and the time of the chosen joint action."""

    m: int
    """Number of charging points (depot included); a_dis >= m observes."""
    observe: tuple[float, float]
    """Observation time range, time units."""
    charge: tuple[float, float]
    """Charging time range, time units."""

    @classmethod
    def from_params(cls, m: int, params: PhysicalParams) -> TimeMap:
        return cls(
            m,
            (float(params.tau_min), float(max(params.tau_max_choices))),
            (0.0, float(params.max_charge_time)),
        )

    def to_time(self, a_dis: int, u: float) -> float:
        lo, hi = self.observe if a_dis >= self.m else self.charge
        return lo + (float(np.clip(u, -1.0, 1.0)) + 1.0) * 0.5 * (hi - lo)

    def to_times(self, a_dis: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``to_time`` for arrays: (B,) joint actions and (B,) u -> (B,) float64 times."""
        observing = np.asarray(a_dis) >= self.m
        lo = np.where(observing, self.observe[0], self.charge[0])
        hi = np.where(observing, self.observe[1], self.charge[1])
        return lo + (np.clip(np.asarray(u, dtype=np.float64), -1.0, 1.0) + 1.0) * 0.5 * (hi - lo)

    def to_unit(self, a_dis: int, time: float) -> float:
        lo, hi = self.observe if a_dis >= self.m else self.charge
        return float(np.clip(2.0 * (time - lo) / (hi - lo) - 1.0, -1.0, 1.0))
