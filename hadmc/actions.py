"""The joint hybrid action (SPEC 7) and the normalised time the decoder works in.

The decoder's continuous output u lies in [-1, 1]; its meaning depends on a_dis = m a + c_k:
an observation time in [tau_min, max tau_max] when a = 1, a charging time in
[0, capacity / gamma_c] when a = 0 (the same ranges as the joint Box adapter).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drone_charger_marl.params import PhysicalParams


@dataclasses.dataclass(frozen=True)
class TimeRanges:
    """Affine maps between u in [-1, 1] and the time of the chosen joint action."""

    m: int
    """Number of charging points (depot included); a_dis >= m observes."""
    observe: tuple[float, float]
    """Observation time range, time units."""
    charge: tuple[float, float]
    """Charging time range, time units."""

    @classmethod
    def from_params(cls, m: int, params: PhysicalParams) -> TimeRanges:
        return cls(
            m,
            (float(params.tau_min), float(max(params.tau_max_choices))),
            (0.0, float(params.max_charge_time)),
        )

    def _range(self, a_dis: int) -> tuple[float, float]:
        return self.observe if a_dis >= self.m else self.charge

    def to_time(self, a_dis: int, u: float) -> float:
        lo, hi = self._range(a_dis)
        return lo + (float(np.clip(u, -1.0, 1.0)) + 1.0) * 0.5 * (hi - lo)

    def to_unit(self, a_dis: int, time: float) -> float:
        lo, hi = self._range(a_dis)
        return float(np.clip(2.0 * (time - lo) / (hi - lo) - 1.0, -1.0, 1.0))
