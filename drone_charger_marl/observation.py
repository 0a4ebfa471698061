"""The observation vector (the paper's state), updated in place each stage.

Layout (float32, every agent sees the same vector; ``A`` = area size, ``T`` =
TIME_SCALE_PER_POI * (n + 1), ``tau_s`` = max tau_max choice, ``chg_s`` = capacity/gamma_c):

==========  =====  ==============================================================
block       size   features
==========  =====  ==============================================================
drone       10     x/A, y/A, energy/capacity, clock/T, PoIs done/n, next target
                   x/A, y/A (p_{i+1} or the depot), speed/25, gamma_f, gamma_o
charger     6      x/A, y/A of c_j (where it is or is heading), free time/T,
                   max(0, free time - drone clock)/T, speed/10, gamma_c/6
PoIs        5 n    per PoI in order: x/A, y/A, tau_min/tau_s, tau_max/tau_s,
                   assigned tau/tau_s (0 until observed)
charging    3 m    per point (depot first): x/A, y/A, total charging time there/chg_s
==========  =====  ==============================================================

``observation="relative"`` (an env option; the default ``"spec"`` is the table above) appends
``3 + 3 m`` entries, the model's physical quantities seen from the drone's current position x
(``air`` = capacity / gamma_f, the time a full battery flies; ``e`` = capacity):

==========  =====  ==============================================================
block       size   features
==========  =====  ==============================================================
relative    3      t(x, p_{i+1})/air (the depot once all PoIs are done); energy left
                   after flying there and observing it for tau_min (after flying home
                   when i = n), (e_x - gamma_f t - gamma_o tau_min)/e, signed: >= 0
                   exactly when observing is allowed; stages left before truncation
                   / (3 (n + 1))
per point   3 m    per charging point k: t(x, c_k)/air; energy left on arrival,
                   (e_x - gamma_f t(x, c_k))/e, signed; the charger's travel time
                   t~(c_j, c_k)/air from its point c_j
==========  =====  ==============================================================

Every entry is a function of the state and the deployment's physics only (no heuristic's or
solver's choice or value), so a learner that uses it keeps knowledge ``none``.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from drone_charger_marl import constants as C
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.simulator import Simulator
from drone_charger_marl.spaces import CLOCK_HIGH

DRONE_SIZE = 10
CHARGER_SIZE = 6
POI_SIZE = 5
CP_SIZE = 3
RELATIVE_SIZE = 3
RELATIVE_CP_SIZE = 3
OBSERVATIONS = ("spec", "relative")
"""The env's ``observation=`` option; SPEC's observation is ``"spec"``, the default."""


def check_observation(observation: object) -> str:
    """``observation`` if it is one of ``OBSERVATIONS``, else a ``ConfigError`` naming the option."""
    if not isinstance(observation, str) or observation not in OBSERVATIONS:
        raise ConfigError(f"observation ({observation!r}) must be one of {list(OBSERVATIONS)}.")
    return observation


def spec_size(n: int, m: int) -> int:
    """Length of SPEC's observation (the ``"spec"`` mode; the ``"relative"`` block starts here)."""
    return DRONE_SIZE + CHARGER_SIZE + POI_SIZE * n + CP_SIZE * m


def observation_size(n: int, m: int, observation: str = "spec") -> int:
    extra = RELATIVE_SIZE + RELATIVE_CP_SIZE * m if check_observation(observation) == "relative" else 0
    return spec_size(n, m) + extra


def poi_count(obs_dim: int, m: int) -> int:
    """n from the length of a ``"spec"`` observation and m (the inverse of ``spec_size``)."""
    return (obs_dim - DRONE_SIZE - CHARGER_SIZE - CP_SIZE * m) // POI_SIZE


def charging_points_start(obs_dim: int, m: int) -> int:
    """Where the m charging-point blocks begin in an observation of length ``obs_dim``."""
    return DRONE_SIZE + CHARGER_SIZE + POI_SIZE * poi_count(obs_dim, m)


def observation_space(n: int, m: int, observation: str = "spec") -> spaces.Box:
    base = spec_size(n, m)
    size = observation_size(n, m, observation)
    low = np.zeros(size, dtype=np.float32)
    high = np.full(size, 1.0, dtype=np.float32)
    high[[3, DRONE_SIZE + 2, DRONE_SIZE + 3]] = CLOCK_HIGH
    high[[7, 8, 9, DRONE_SIZE + 4, DRONE_SIZE + 5]] = 10.0  # parameter ratios
    cp0 = DRONE_SIZE + CHARGER_SIZE + POI_SIZE * n
    high[cp0 + 2 : base : CP_SIZE] = CLOCK_HIGH  # charging time summed over visits
    if size > base:  # relative: times in air units, signed energy margins, stages left in [0, 1]
        high[base:] = CLOCK_HIGH
        high[base + 2] = 1.0
        low[base + 1] = -CLOCK_HIGH
        low[base + RELATIVE_SIZE + 1 :: RELATIVE_CP_SIZE] = -CLOCK_HIGH
    return spaces.Box(low, high, dtype=np.float32)


class ObservationEncoder:
    """Keeps one observation vector and rewrites only what a stage changed."""

    def __init__(self, sim: Simulator, observation: str = "spec") -> None:
        self.sim = sim
        self.observation = check_observation(observation)
        d = sim.deployment
        p = d.params
        n, m = d.n, d.m
        self.area = p.area_size
        self.time_scale = C.TIME_SCALE_PER_POI * (n + 1)
        self.tau_scale = max(p.tau_max_choices)
        self.charge_scale = p.max_charge_time
        self.poi0 = DRONE_SIZE + CHARGER_SIZE
        self.cp0 = self.poi0 + POI_SIZE * n
        base = np.zeros(observation_size(n, m, observation), dtype=np.float32)
        base[7:10] = (p.drone_speed / C.DRONE_SPEED, p.gamma_f / C.GAMMA_F, p.gamma_o / C.GAMMA_O)
        base[DRONE_SIZE + 4 : DRONE_SIZE + 6] = (p.charger_speed / C.CHARGER_SPEED, p.gamma_c / C.GAMMA_C)
        pois = base[self.poi0 : self.cp0].reshape(n, POI_SIZE)
        pois[:, :2] = d.poi_xy / self.area
        pois[:, 2] = d.tau_min / self.tau_scale
        pois[:, 3] = d.tau_max / self.tau_scale
        cps = base[self.cp0 : self.cp0 + CP_SIZE * m].reshape(m, CP_SIZE)
        cps[:, :2] = d.cp_xy / self.area
        self.base = base
        self.xy = (sim.nodes_xy / self.area).tolist()
        self.vec = base.copy()
        self.rel0 = spec_size(n, m) if observation == "relative" else None
        self.air = p.capacity / p.gamma_f
        self.t_charger = np.array(sim.t_charger)

    def reset(self) -> np.ndarray:
        self.vec[:] = self.base
        return self.update()

    def update(self) -> np.ndarray:
        """Refresh the dynamic entries from the simulator; returns the live vector."""
        s, v = self.sim, self.vec
        ts = self.time_scale
        x, y = self.xy[s.pos]
        nx, ny = self.xy[s.next_node()]
        cx, cy = self.xy[s.cp]
        v[0:7] = (x, y, s.energy / s.capacity, s.t_d / ts, s.done / s.n, nx, ny)
        v[DRONE_SIZE : DRONE_SIZE + 4] = (cx, cy, s.t_c / ts, max(0.0, s.t_c - s.t_d) / ts)
        if s.done:
            v[self.poi0 + POI_SIZE * (s.done - 1) + 4] = s.tau_assigned[s.done - 1] / self.tau_scale
        v[self.cp0 + CP_SIZE * s.cp + 2] = s.cp_charge[s.cp] / self.charge_scale
        if self.rel0 is not None:
            self._relative(v, self.rel0)
        return v

    def _relative(self, v: np.ndarray, r: int) -> None:
        """The ``"relative"`` block (module docstring); ``vector.BatchedSimulator.refresh`` computes
        the same floats in the same order."""
        s, air = self.sim, self.air
        flight = s.t_drone[s.pos][s.next_node()]
        need = s.gamma_f * flight
        if s.done < s.n:
            need = need + s.gamma_o * s.tau_min[s.done]
        v[r] = flight / air
        v[r + 1] = (s.energy - need) / s.capacity
        v[r + 2] = (s.max_stages - s.stage) / s.max_stages
        to_cp = s.t_drone_np[s.pos, : s.m]
        cps = v[r + RELATIVE_SIZE :].reshape(s.m, RELATIVE_CP_SIZE)
        cps[:, 0] = to_cp / air
        cps[:, 1] = (s.energy - s.gamma_f * to_cp) / s.capacity
        cps[:, 2] = self.t_charger[s.cp] / air
