"""A deployment: PoIs in visiting order, charging points (depot first), parameters.

``Deployment.to_dict()`` is also the shipped data format (SPEC 8). ``from_dict`` validates
every field and names the source file, the field and the rule it breaks.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from drone_charger_marl.errors import ConfigError, DeploymentError
from drone_charger_marl.feasibility import is_feasible_layout
from drone_charger_marl.params import PhysicalParams, _finite, _show


def clockwise_angle(x: float, y: float, centre: tuple[float, float]) -> float:
    """Angle of (x, y) around ``centre`` from 12 o'clock, clockwise, in [0, 2*pi)."""
    a = math.atan2(x - centre[0], y - centre[1])
    return a if a >= 0.0 else a + 2.0 * math.pi


@dataclasses.dataclass(frozen=True, eq=False)
class Deployment:
    """One problem instance. Arrays are read-only; ``pois`` are in visiting order."""

    id: str
    scenario: str
    type: str
    seed: int | None
    poi_xy: np.ndarray
    """(n, 2) PoI coordinates in visiting order."""
    tau_min: np.ndarray
    """(n,) minimum observation times."""
    tau_max: np.ndarray
    """(n,) maximum useful observation times."""
    cp_xy: np.ndarray
    """(m, 2) charging point coordinates; row 0 is the depot."""
    params: PhysicalParams = dataclasses.field(default_factory=PhysicalParams)
    extra: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Extra fields of the source dict, kept on a round trip."""

    def __post_init__(self) -> None:
        """Arrays as read-only float64 of consistent shapes, finite; ``from_dict`` checks the rest
        (area, order, depot, feasibility). A deployment built in Python is checked too, so that the
        env never meets a shape or a NaN it cannot step."""
        if not isinstance(self.params, PhysicalParams):
            raise DeploymentError(
                f"deployment {_show(self.id)}: params ({_show(self.params)}) must be a PhysicalParams."
            )
        for name in ("poi_xy", "tau_min", "tau_max", "cp_xy"):
            value = getattr(self, name)
            try:
                arr = np.array(value, dtype=np.float64)
            except (TypeError, ValueError, OverflowError):
                raise DeploymentError(
                    f"deployment {_show(self.id)}: {name} ({_show(value)}) must be an array of numbers."
                ) from None
            if not np.isfinite(arr).all():
                raise DeploymentError(f"deployment {_show(self.id)}: {name} ({_show(value)}) must be finite.")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        n = self.poi_xy.shape[0] if self.poi_xy.ndim == 2 else 0
        m = self.cp_xy.shape[0] if self.cp_xy.ndim == 2 else 0
        shapes = {"poi_xy": (n, 2), "tau_min": (n,), "tau_max": (n,), "cp_xy": (m, 2)}
        for name, shape in shapes.items():
            arr = getattr(self, name)
            if arr.shape != shape or shape[0] < 1:
                raise DeploymentError(
                    f"deployment {_show(self.id)}: {name} has shape {arr.shape}; poi_xy must be (n, 2), "
                    "tau_min and tau_max (n,), cp_xy (m, 2), with n >= 1 PoIs and m >= 1 charging points."
                )
        if not ((self.tau_min > 0.0).all() and (self.tau_max >= self.tau_min).all()):
            raise DeploymentError(
                f"deployment {_show(self.id)}: observation times must have 0 < tau_min <= tau_max at every PoI."
            )

    @property
    def n(self) -> int:
        """Number of PoIs."""
        return int(self.poi_xy.shape[0])

    @property
    def m(self) -> int:
        """Number of charging points, depot included."""
        return int(self.cp_xy.shape[0])

    @property
    def zeta(self) -> np.ndarray:
        """PoI importance zeta_i = tau_max_i / sum_j tau_max_j."""
        return self.tau_max / self.tau_max.sum()

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "id": self.id,
            "scenario": self.scenario,
            "type": self.type,
            "seed": self.seed,
            "pois": [
                {"x": float(x), "y": float(y), "tau_min": float(lo), "tau_max": float(hi)}
                for (x, y), lo, hi in zip(self.poi_xy, self.tau_min, self.tau_max)
            ],
            "charging_points": [{"x": float(x), "y": float(y)} for x, y in self.cp_xy],
            "params": self.params.to_dict(),
        }
        for key, value in self.extra.items():
            d.setdefault(key, value)
        return d

    @classmethod
    def from_dict(cls, d: Any, source: str = "<dict>", *, feasible: bool = True) -> Deployment:
        """Build and validate a deployment; errors name ``source``, the field and the rule.

        ``feasible``: also refuse an infeasible deployment (``check_feasible``, ~3 ms); the shipped
        standard set passes False, as its files are regenerated by the generator, which only
        returns feasible deployments (``python -m drone_charger_marl.standard_set --check``).
        """

        def fail(field: str, rule: str) -> DeploymentError:
            return DeploymentError(f"{source}: deployment field {field!r} {rule}")

        if not isinstance(d, dict):
            raise DeploymentError(f"{source}: a deployment must be a JSON object, got {type(d).__name__}.")
        for key in ("id", "scenario", "type", "pois", "charging_points"):
            if key not in d:
                raise fail(key, "is missing.")
        ident = d["id"]
        if not isinstance(ident, str) or not ident or not ident.isprintable():
            raise fail("id", f"({_show(ident)}) must be a non-empty string of printable characters.")
        src = f"{source} [{ident}]"

        def bad(field: str, rule: str) -> DeploymentError:
            return DeploymentError(f"{src}: field {field!r} {rule}")

        if not isinstance(d["scenario"], str):
            raise bad("scenario", f"({_show(d['scenario'])}) must be a string.")
        if not isinstance(d["type"], str) or d["type"] not in ("A", "R"):
            raise bad("type", f"({_show(d['type'])}) must be 'A' or 'R'.")
        seed = d.get("seed")
        if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool) or seed < 0):
            raise bad("seed", f"({_show(seed)}) must be an integer >= 0 (the generator's seed) or null.")
        try:
            params = PhysicalParams.from_dict(d.get("params", {}))
        except (ConfigError, TypeError) as e:
            raise bad("params", f"is invalid: {e}") from e

        def number(field: str, value: Any) -> float:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not _finite(value):
                raise bad(field, f"({_show(value)}) must be a finite number.")
            return float(value)

        def in_area(field: str, value: Any) -> float:
            v = number(field, value)
            if not 0.0 <= v <= params.area_size:
                raise bad(field, f"({v}) must lie in [0, {params.area_size}].")
            return v

        pois = d["pois"]
        if not isinstance(pois, list) or not pois:
            raise bad("pois", "must be a non-empty list of {x, y, tau_min, tau_max}.")
        xy, lo, hi = [], [], []
        for k, p in enumerate(pois):
            if not isinstance(p, dict):
                raise bad(f"pois[{k}]", f"({_show(p)}) must be an object with x, y, tau_min, tau_max.")
            for key in ("x", "y", "tau_min", "tau_max"):
                if key not in p:
                    raise bad(f"pois[{k}].{key}", "is missing.")
            xy.append((in_area(f"pois[{k}].x", p["x"]), in_area(f"pois[{k}].y", p["y"])))
            t_lo = number(f"pois[{k}].tau_min", p["tau_min"])
            t_hi = number(f"pois[{k}].tau_max", p["tau_max"])
            if t_lo <= 0:
                raise bad(f"pois[{k}].tau_min", f"({t_lo}) must be > 0.")
            if t_hi < t_lo:
                raise bad(f"pois[{k}].tau_max", f"({t_hi}) must be >= tau_min ({t_lo}).")
            lo.append(t_lo)
            hi.append(t_hi)
        angles = [clockwise_angle(x, y, params.depot) for x, y in xy]
        for k in range(1, len(angles)):
            if angles[k] < angles[k - 1]:
                raise bad(
                    "pois",
                    f"must be in visiting order (clockwise from 12 o'clock around the depot); "
                    f"pois[{k}] comes before pois[{k - 1}].",
                )
        cps = d["charging_points"]
        if not isinstance(cps, list) or not cps:
            raise bad("charging_points", "must be a non-empty list of {x, y} (the depot first).")
        cxy = []
        for k, c in enumerate(cps):
            if not isinstance(c, dict) or "x" not in c or "y" not in c:
                raise bad(f"charging_points[{k}]", f"({_show(c)}) must be an object with x and y.")
            cxy.append(
                (in_area(f"charging_points[{k}].x", c["x"]), in_area(f"charging_points[{k}].y", c["y"]))
            )
        if cxy[0] != params.depot:
            raise bad("charging_points[0]", f"({cxy[0]}) must be the depot {params.depot}.")
        known = {"id", "scenario", "type", "seed", "pois", "charging_points", "params"}
        extra = {k: v for k, v in d.items() if k not in known}
        out = cls(
            id=ident,
            scenario=d["scenario"],
            type=d["type"],
            seed=seed,
            poi_xy=np.array(xy),
            tau_min=np.array(lo),
            tau_max=np.array(hi),
            cp_xy=np.array(cxy),
            params=params,
            extra=extra,
        )
        if feasible:
            check_feasible(out, src)
        else:
            mark_feasible(out)
        return out

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Deployment) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(self.id)

    def __repr__(self) -> str:
        return f"Deployment(id={self.id!r}, n={self.n}, m={self.m})"


_FEASIBLE = "_feasible"


def mark_feasible(d: Deployment) -> Deployment:
    """Record on ``d`` that it is known to be feasible (checked, generated or shipped)."""
    object.__setattr__(d, _FEASIBLE, True)
    return d


def check_feasible(d: Deployment, field: str = "deployment") -> None:
    """Refuse (``DeploymentError`` naming ``field``) a deployment that no schedule can complete:
    ``feasibility.is_feasible_layout``. The result is remembered on ``d``, so an env built again on the same
    object (or on a shipped deployment, marked at load time) pays nothing."""
    if d.__dict__.get(_FEASIBLE):
        return
    if not is_feasible_layout(d.poi_xy, d.tau_min, d.cp_xy, d.params):
        raise DeploymentError(
            f"{field}: deployment {d.id!r} is infeasible: no schedule observes every PoI for its tau_min "
            "without depleting the battery (drone_charger_marl.feasibility, SPEC 2)."
        )
    mark_feasible(d)
