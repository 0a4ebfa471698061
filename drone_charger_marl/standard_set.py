"""The standard deployment set: 8 scenarios x (100 train + 50 test), shipped as data.

Seeds: deployment k of (scenario s, split p) uses
``seed = 100_000 * (1 + SCENARIOS.index(s)) + 10_000 * SPLITS.index(p) + k``;
its id is ``f"{s}/{p}/{k:03d}"``. The shipped files are the standard; ``build_split``
regenerates them exactly (``python -m drone_charger_marl.standard_set --check``).

Generator deployments (the ``"generator"`` training distribution): deployment j of scenario s
uses ``seed = GENERATOR_SEED_BASE + GENERATOR_SEED_STRIDE * SCENARIOS.index(s) + j`` (j below
the stride), id ``f"{s}/generator/{j:07d}"``. Every standard seed is below 1,000,000 (at most
810,049) and every generator seed is at least 50,000,000, so the two sets share no seed.
"""

from __future__ import annotations

import argparse
import functools
import importlib.resources
import json
import pathlib
import sys
from typing import Any

from drone_charger_marl import constants as C
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.errors import ConfigError, DeploymentError, UnknownNameError
from drone_charger_marl.generation import generate_deployment

DATA_PACKAGE = "drone_charger_marl.data"
TRAIN_DISTRIBUTIONS = C.TRAIN_DISTRIBUTIONS
GENERATOR_SEED_BASE = 50_000_000
"""The first generator seed; above every standard seed (``deployment_seed`` stays below 10**6)."""
GENERATOR_SEED_STRIDE = 10_000_000
"""Generator seeds per scenario: scenario s has [BASE + STRIDE * index(s), BASE + STRIDE * (index(s) + 1))."""


def check_scenario(scenario: str) -> str:
    if scenario not in C.SCENARIO_SIZES:
        raise UnknownNameError(f"scenario ({scenario!r}) is not one of {list(C.SCENARIOS)}.")
    return scenario


def check_split(split: str) -> str:
    if split not in C.SPLIT_SIZES:
        raise UnknownNameError(f"split ({split!r}) is not one of {list(C.SPLITS)}.")
    return split


def deployment_seed(scenario: str, split: str, index: int) -> int:
    """The documented seed of deployment ``index`` of (scenario, split)."""
    check_scenario(scenario)
    check_split(split)
    return 100_000 * (1 + C.SCENARIOS.index(scenario)) + 10_000 * C.SPLITS.index(split) + index


def deployment_id(scenario: str, split: str, index: int) -> str:
    return f"{scenario}/{split}/{index:03d}"


def generator_seed(scenario: str, index: int) -> int:
    """The seed of generator deployment ``index`` of ``scenario`` (module docstring)."""
    check_scenario(scenario)
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < GENERATOR_SEED_STRIDE:
        raise ConfigError(f"index ({index!r}) must be an integer in [0, {GENERATOR_SEED_STRIDE}).")
    return GENERATOR_SEED_BASE + GENERATOR_SEED_STRIDE * C.SCENARIOS.index(scenario) + index


@functools.lru_cache(maxsize=4)
def _generated(scenario: str, count: int, start: int) -> tuple[Deployment, ...]:
    kind, n, m = C.SCENARIO_SIZES[scenario]
    return tuple(
        generate_deployment(
            kind,
            n,
            m,
            generator_seed(scenario, j),
            deployment_id=f"{scenario}/generator/{j:07d}",
            scenario=scenario,
        )
        for j in range(start, start + count)
    )


def generator_deployments(scenario: str, count: int, start: int = 0) -> list[Deployment]:
    """``count`` fresh deployments of ``scenario``'s own generator (SPEC 2), indices ``start`` on:
    seeds disjoint from the standard set's, the same list on every call (a few ms each to draw)."""
    check_scenario(scenario)
    for name, value in (("count", count), ("start", start)):
        if isinstance(value, bool) or not isinstance(value, int) or value < (1 if name == "count" else 0):
            raise ConfigError(f"{name} ({value!r}) must be an integer >= {1 if name == 'count' else 0}.")
    if start + count > GENERATOR_SEED_STRIDE:
        raise ConfigError(
            f"start + count ({start + count}) must be at most {GENERATOR_SEED_STRIDE} (seeds per scenario)."
        )
    return list(_generated(scenario, count, start))


def build_split(scenario: str, split: str) -> list[Deployment]:
    """Regenerate a split of the standard set from its seeds."""
    kind, n, m = C.SCENARIO_SIZES[check_scenario(scenario)]
    return [
        generate_deployment(
            kind,
            n,
            m,
            deployment_seed(scenario, split, k),
            deployment_id=deployment_id(scenario, split, k),
            scenario=scenario,
        )
        for k in range(C.SPLIT_SIZES[check_split(split)])
    ]


def file_name(scenario: str, split: str) -> str:
    return f"{scenario}_{split}.json"


def dumps_split(deployments: list[Deployment]) -> str:
    """The shipped text of a split: a JSON list, one deployment per line."""
    return "[\n" + ",\n".join(json.dumps(d.to_dict()) for d in deployments) + "\n]\n"


def parse_split(text: str, source: str, *, feasible: bool = True) -> list[Deployment]:
    try:
        raw: Any = json.loads(text)
    except json.JSONDecodeError as e:
        raise DeploymentError(f"{source}: not valid JSON ({e}).") from e
    if not isinstance(raw, list):
        raise DeploymentError(f"{source}: must hold a JSON list of deployments, got {type(raw).__name__}.")
    return [Deployment.from_dict(d, source=source, feasible=feasible) for d in raw]


def load_deployment_file(path: str | pathlib.Path) -> list[Deployment]:
    """Load and validate a deployment file (a JSON list in the shipped format)."""
    path = pathlib.Path(path)
    return parse_split(path.read_text(), str(path))


@functools.cache
def _load_cached(scenario: str, split: str) -> tuple[Deployment, ...]:
    name = file_name(scenario, split)
    resource = importlib.resources.files(DATA_PACKAGE).joinpath(name)
    # shipped: regenerated by the generator (feasible by construction), so not re-checked here
    return tuple(parse_split(resource.read_text(), f"{DATA_PACKAGE}/{name}", feasible=False))


def load_deployments(scenario: str, split: str = "test") -> list[Deployment]:
    """The shipped standard deployments of (scenario, split), ids ``S/split/000`` ..."""
    return list(_load_cached(check_scenario(scenario), check_split(split)))


@functools.cache
def _index() -> dict[str, Deployment]:
    return {d.id: d for s in C.SCENARIOS for p in C.SPLITS for d in _load_cached(s, p)}


def get_deployment(deployment_id: str) -> Deployment:
    """A standard deployment by its id, e.g. ``"SA1/test/007"``."""
    try:
        return _index()[deployment_id]
    except KeyError:
        raise UnknownNameError(
            f"deployment ({deployment_id!r}) is not a standard deployment id "
            "(format 'SA1/test/007': scenario/split/index)."
        ) from None


def data_dir() -> pathlib.Path:
    return pathlib.Path(str(importlib.resources.files(DATA_PACKAGE)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="regenerate and write the data files")
    parser.add_argument("--check", action="store_true", help="check the shipped files byte for byte")
    args = parser.parse_args(argv)
    bad = 0
    for s in C.SCENARIOS:
        for p in C.SPLITS:
            text = dumps_split(build_split(s, p))
            path = data_dir() / file_name(s, p)
            if args.write:
                path.write_text(text)
            elif path.read_text() != text:
                print(f"MISMATCH {path}")
                bad += 1
    print("ok" if not bad else f"{bad} files differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
