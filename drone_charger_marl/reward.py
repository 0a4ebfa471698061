"""The training reward (SPEC 5): the paper's four cases in one function, or sparse.

Kept apart from the dynamics so a test can check it against hand-computed values and so a
user can read the whole signal in one place. The leaderboard never scores rewards.
"""

from __future__ import annotations

import dataclasses
import math

from drone_charger_marl import constants as C
from drone_charger_marl.errors import ConfigError

REWARD_KINDS = ("paper", "sparse")


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Parameters of the reward. Defaults are the paper's (SPEC 5)."""

    kind: str = "paper"
    """``"paper"``: the four cases of the paper, every stage. ``"sparse"``: 0 at every stage
    but the last, which pays the objective u(E)/t(E) on success (0 on failure/truncation)."""
    xi1_numerator: float = C.XI1_NUMERATOR
    """xi1 = xi1_numerator / delta_t1 when the lookahead condition holds (the equations: 1;
    the paper's table writes "xi1 = 3")."""
    xi2: float = C.XI2
    """Case B pays nothing when the flight to c_k costs >= xi2 * e_x; in (0, 1)."""
    xi3: float = C.XI3
    """Case C penalty scale, <= 0."""
    xi4: float = C.XI4
    """Case D completion scale, >= 0."""

    def __post_init__(self) -> None:
        if self.kind not in REWARD_KINDS:
            raise ConfigError(f"reward kind ({self.kind!r}) must be one of {REWARD_KINDS}.")
        for name in ("xi1_numerator", "xi2", "xi3", "xi4"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"{name} ({v!r}) must be a finite number.")
        if not 0.0 < self.xi2 < 1.0:
            raise ConfigError(f"xi2 ({self.xi2!r}) must lie in (0, 1).")
        if self.xi3 > 0:
            raise ConfigError(f"xi3 ({self.xi3!r}) must be <= 0 (a penalty).")
        if self.xi4 < 0:
            raise ConfigError(f"xi4 ({self.xi4!r}) must be >= 0.")
        if self.xi1_numerator < 0:
            raise ConfigError(f"xi1_numerator ({self.xi1_numerator!r}) must be >= 0.")


def efficiency(done: int, utility: float, clock: float) -> float:
    """The paper's incentive ``i * u(E_i) / t(E_i)``; 0 where t = 0."""
    return done * utility / clock if clock > 0.0 else 0.0


def stage_reward(
    cfg: RewardConfig,
    case: str,
    *,
    done: int,
    n: int,
    utility: float,
    clock: float,
    energy_start: float,
    capacity: float,
    gamma_f: float = C.GAMMA_F,
    gamma_o: float = C.GAMMA_O,
    flight: float = 0.0,
    tau: float = 0.0,
    lookahead_flight: float = 0.0,
    tau_max_next: float = 0.0,
    energy_arrival: float = 0.0,
    charge_time: float = 0.0,
    charger_travel: float = 0.0,
    flight_to_next: float = 0.0,
    utility_sum_nu: float = 0.0,
    success: bool = False,
) -> float:
    """Reward of one executed stage.

    ``case`` is ``"obs"`` (A), ``"chg"`` (B), ``"fail"`` (C: depletion or no way on),
    ``"end"`` (D: home after p_n) or ``"none"`` (sparse non-terminal). ``done``, ``utility``
    and ``clock`` are taken at the end of the stage (PoIs observed, u(E), drone clock t(E)).

    Case A: ``flight`` = t(x, p_{i+1}), ``tau`` the applied observation time,
    ``lookahead_flight`` = t(p_{i+1}, c_k), ``tau_max_next`` = tau_max_{i+1},
    ``energy_start`` = e_x.
    Case B: ``flight`` = t(x, c_k), ``energy_arrival`` = e_k, ``charge_time`` = applied
    tau~, ``charger_travel`` = t~(c_j, c_k), ``flight_to_next`` = t(c_k, p_{i+1}).
    Case C: ``utility_sum_nu`` = sum of nu_l over observed PoIs.
    """
    if cfg.kind == "sparse":
        return utility / clock if (success and clock > 0.0) else 0.0
    if case == "obs":
        dt1 = max(1.0, flight + lookahead_flight)
        de1 = gamma_f * dt1
        de1_prime = de1 + gamma_o * tau_max_next
        xi1 = cfg.xi1_numerator / dt1 if (de1_prime <= energy_start and de1 <= capacity / 2.0) else 0.0
        ratio = tau / flight if flight > 0.0 else 0.0
        return efficiency(done, utility, clock) * (ratio + xi1)
    if case == "chg":
        de2 = gamma_f * flight
        if de2 >= cfg.xi2 * energy_start:
            return 0.0
        dt2 = max(1.0, max(flight, charger_travel)) + flight_to_next
        return efficiency(done, utility, clock) * (capacity / energy_arrival) * (charge_time / dt2)
    if case == "fail":
        return cfg.xi3 * (n - utility_sum_nu)
    if case == "end":
        return cfg.xi4 * utility / clock if clock > 0.0 else 0.0
    raise ConfigError(f"case ({case!r}) must be one of 'obs', 'chg', 'fail', 'end'.")
