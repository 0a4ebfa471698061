"""Physical parameters of a deployment: a frozen, validated config (defaults = SPEC 1)."""

from __future__ import annotations

import dataclasses
import math
import numbers
import re
from typing import Any

import numpy as np

from drone_charger_marl import constants as C
from drone_charger_marl.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class PhysicalParams:
    """World and vehicle parameters. Defaults are SPEC v1; changing any changes scores."""

    area_size: float = C.AREA_SIZE
    """Side of the square area, distance units."""
    depot_x: float = C.DEPOT[0]
    """Depot x coordinate, distance units."""
    depot_y: float = C.DEPOT[1]
    """Depot y coordinate, distance units."""
    drone_speed: float = C.DRONE_SPEED
    """Drone speed, distance per time unit."""
    charger_speed: float = C.CHARGER_SPEED
    """Charger speed, distance per time unit."""
    capacity: float = C.CAPACITY
    """Battery capacity e, energy units."""
    gamma_f: float = C.GAMMA_F
    """Flight consumption, energy per time unit."""
    gamma_o: float = C.GAMMA_O
    """Observation consumption, energy per time unit."""
    gamma_c: float = C.GAMMA_C
    """Charging rate, energy per time unit."""
    tau_min: float = C.TAU_MIN
    """Minimum observation time of every PoI, time units."""
    tau_max_choices: tuple[float, ...] = C.TAU_MAX_CHOICES
    """tau_max of each PoI is drawn uniformly from these, time units."""
    cp_radius: float = C.CP_RADIUS_TYPE_A
    """Type-A charging points lie within this distance of a PoI."""
    min_dist_factor: float = C.MIN_DIST_FACTOR
    """PoIs keep pairwise distance >= min_dist_factor * area_size / sqrt(n)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if f.name != "tau_max_choices":
                _number(f.name, getattr(self, f.name))
        choices = self.tau_max_choices
        if isinstance(choices, (str, bytes)) or not isinstance(choices, (tuple, list, np.ndarray)):
            raise ConfigError(
                f"tau_max_choices ({_show(choices)}) must be a tuple of numbers, got {type(choices).__name__}."
            )
        for k, t in enumerate(choices):
            _number(f"tau_max_choices[{k}]", t)
        object.__setattr__(self, "tau_max_choices", tuple(_to_float(t) for t in choices))
        positive = (
            "area_size",
            "drone_speed",
            "charger_speed",
            "capacity",
            "gamma_f",
            "gamma_c",
            "tau_min",
        )
        for name in positive:
            value = getattr(self, name)
            if not _finite(value) or value <= 0:
                raise ConfigError(f"{name} ({_show(value)}) must be a finite number > 0.")
        if not math.isfinite(self.capacity / self.gamma_c):  # the charger's Box bound would be inf
            raise ConfigError(
                f"capacity / gamma_c ({_show(self.capacity)} / {_show(self.gamma_c)}), the time to charge "
                "a full battery, must be finite."
            )
        for name in ("gamma_o", "cp_radius", "min_dist_factor"):
            value = getattr(self, name)
            if not _finite(value) or value < 0:
                raise ConfigError(f"{name} ({_show(value)}) must be a finite number >= 0.")
        for name in ("depot_x", "depot_y"):
            value = getattr(self, name)
            if not _finite(value) or not (0.0 <= value <= self.area_size):
                raise ConfigError(f"{name} ({_show(value)}) must lie in [0, area_size={self.area_size}].")
        if not self.tau_max_choices or any(
            not math.isfinite(t) or t < self.tau_min for t in self.tau_max_choices
        ):
            raise ConfigError(
                f"tau_max_choices ({_show(self.tau_max_choices)}) must be a non-empty tuple of "
                f"finite times >= tau_min ({_show(self.tau_min)})."
            )
        for f in dataclasses.fields(self):  # plain floats: np.float32 or Fraction would not go to JSON
            if f.name != "tau_max_choices":
                object.__setattr__(self, f.name, float(getattr(self, f.name)))

    @property
    def depot(self) -> tuple[float, float]:
        return (self.depot_x, self.depot_y)

    @property
    def max_charge_time(self) -> float:
        """Time to charge an empty battery full, time units."""
        return self.capacity / self.gamma_c

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["tau_max_choices"] = list(self.tau_max_choices)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PhysicalParams:
        if not isinstance(d, dict):
            raise ConfigError(f"params ({_show(d)}) must be a dict of PhysicalParams fields.")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known, key=repr)  # keys of mixed types (1, "a") do not sort
        if unknown:
            raise ConfigError(f"params has unknown fields {unknown}; allowed: {sorted(known)}.")
        kwargs = dict(d)
        if isinstance(kwargs.get("tau_max_choices"), list):
            kwargs["tau_max_choices"] = tuple(kwargs["tau_max_choices"])
        return cls(**kwargs)


def _show(value: Any, limit: int = 80) -> str:
    """``repr`` on one line (a refusal is one line), cut to ``limit`` characters, never raising."""
    try:
        text = re.sub(r"\s*\n\s*", " ", repr(value))
    except (ValueError, RecursionError):  # an int of over 4,300 digits
        return f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _number(name: str, value: Any) -> None:
    """A real number, not a bool (``capacity=True`` is refused), nor a string."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ConfigError(
            f"{name} ({_show(value)}) must be a number (int or float, not bool), got {type(value).__name__}."
        )


def _to_float(value: Any) -> float:
    """``float(value)``; an int beyond the float range is inf (then refused as not finite)."""
    try:
        return float(value)
    except OverflowError:
        return math.inf


def _finite(value: Any) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an int beyond the float range
        return False


DEFAULT_PARAMS = PhysicalParams()
