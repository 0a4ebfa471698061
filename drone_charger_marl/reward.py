"""The training reward (SPEC 5): the paper's four cases in one function, sparse, or rate.

Kept apart from the dynamics so a test can check it against hand-computed values and so a
user can read the whole signal in one place. The leaderboard never scores rewards.

``"rate"`` is Dinkelbach's parametric form of the ratio objective u(E)/t(E): each stage pays
the utility it gained minus ``rho`` times the time it took, so an episode that succeeds
returns u(E) - rho t(E), which is >= 0 exactly when its objective is >= rho. ``rho`` is a
public parameter of the env (``set_rate``) that a learner may update from its own results
(``rho_{k+1}`` = the objective of its recent episodes); its rewards are in utility units
(u(E) is in [0, 1]), ``rho`` in utility per time unit (the objective's unit, ~1e-3).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drone_charger_marl import constants as C
from drone_charger_marl.errors import ConfigError

REWARD_KINDS = ("paper", "sparse", "rate")
"""The env's ``reward=`` option; SPEC's default is ``"paper"``."""
RATE_FAILURE = 1.0
"""Default ``rate_failure``: a failed episode of the rate reward returns -1 in all, the most
utility an episode can gain (sum of zeta = 1), so a failure costs as much as a whole task."""
ARRIVAL_ENERGY_FLOOR = 1e-9
"""Case B's e / e_k uses max(e_k, ARRIVAL_ENERGY_FLOOR * e): a drone that reaches the charging point
with a subnormal energy (reachable by observing down to exactly 0, then charging 5e-324) would
otherwise get an infinite reward, or NaN with no PoI observed yet. Above the floor it is SPEC 5's value."""


def check_rate(rate: object, field: str = "rate", unit: str = "utility per time unit") -> float:
    """``rate`` (rho) as a float; it must be a finite number >= 0."""
    ok = not isinstance(rate, (bool, np.bool_)) and isinstance(rate, (int, float, np.floating, np.integer))
    if not ok or not math.isfinite(float(rate)) or float(rate) < 0.0:
        raise ConfigError(f"{field} ({rate!r}) must be a finite number >= 0 ({unit}).")
    return float(rate)


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Parameters of the reward. Defaults are the paper's (SPEC 5)."""

    kind: str = "paper"
    """``"paper"``: the four cases of the paper, every stage. ``"sparse"``: 0 at every stage
    but the last, which pays the objective u(E)/t(E) on success (0 on failure/truncation).
    ``"rate"``: utility gained minus rho x time taken, every stage; a failure pays minus what
    the episode was paid so far and ``rate_failure`` (module docstring)."""
    xi1_numerator: float = C.XI1_NUMERATOR
    """xi1 = xi1_numerator / delta_t1 when the lookahead condition holds (the equations: 1;
    the paper's table writes "xi1 = 3")."""
    xi2: float = C.XI2
    """Case B pays nothing when the flight to c_k costs >= xi2 * e_x; in (0, 1)."""
    xi3: float = C.XI3
    """Case C penalty scale, <= 0."""
    xi4: float = C.XI4
    """Case D completion scale, >= 0."""
    rate: float = 0.0
    """Rate reward: the initial rho (utility per time unit, >= 0); ``set_rate`` changes it on a
    live env. 0 is Dinkelbach's start: the first policies maximise utility alone."""
    rate_failure: float = RATE_FAILURE
    """Rate reward: a failed episode (depletion or Case C) returns ``-rate_failure`` in all, whatever
    it was paid before (its failing stage pays minus that sum and this): neither an early nor a late
    failure is preferred. A truncation is not a failure here, as in the other kinds (the stage pays
    as usual; ``Simulator.failure_reward()`` says what a failure would pay)."""

    def __post_init__(self) -> None:
        if self.kind not in REWARD_KINDS:
            raise ConfigError(f"reward ({self.kind!r}) must be one of {list(REWARD_KINDS)}.")
        check_rate(self.rate)
        check_rate(self.rate_failure, "rate_failure", "utility")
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
    gain: float = 0.0,
    elapsed: float = 0.0,
    rate: float = 0.0,
    paid: float = 0.0,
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
    Rate reward: ``gain`` = utility gained this stage (zeta_i nu_i when observing, else 0),
    ``elapsed`` = drone clock advance of the stage, ``rate`` = rho, ``paid`` = the episode's
    rewards before this stage (what a failure takes back).
    """
    if cfg.kind == "rate":
        if case == "fail":
            return -paid - cfg.rate_failure
        return gain - rate * elapsed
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
        e_k = max(energy_arrival, ARRIVAL_ENERGY_FLOOR * capacity)
        return efficiency(done, utility, clock) * (capacity / e_k) * (charge_time / dt2)
    if case == "fail":
        return cfg.xi3 * (n - utility_sum_nu)
    if case == "end":
        return cfg.xi4 * utility / clock if clock > 0.0 else 0.0
    raise ConfigError(f"case ({case!r}) must be one of 'obs', 'chg', 'fail', 'end'.")
