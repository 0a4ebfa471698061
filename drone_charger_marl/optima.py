"""The certified optimal objective of every standard deployment (SPEC 2 train and test).

Normalised scores (objective / optimum) need the optimum without re-solving, so it ships
with the data set in ``data/optima.json`` ({"spec": "v1", "optima": {id: objective}}).
``baselines.optimal.table`` writes that file; a test re-solves a sample and matches.
"""

from __future__ import annotations

import functools
import json
import pathlib

from drone_charger_marl.constants import SPEC_VERSION
from drone_charger_marl.errors import DeploymentError, UnknownNameError

OPTIMA_FILE = pathlib.Path(__file__).with_name("data") / "optima.json"


@functools.lru_cache(maxsize=1)
def _load() -> dict[str, float]:
    try:
        doc = json.loads(OPTIMA_FILE.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise DeploymentError(f"optima file {OPTIMA_FILE} cannot be read: {e}") from e
    if (
        not isinstance(doc, dict)
        or doc.get("spec") != SPEC_VERSION
        or not isinstance(doc.get("optima"), dict)
    ):
        raise DeploymentError(
            f"optima file {OPTIMA_FILE} must be {{'spec': {SPEC_VERSION!r}, 'optima': {{id: objective}}}}."
        )
    return {str(k): float(v) for k, v in doc["optima"].items()}


def load_optima() -> dict[str, float]:
    """Every standard deployment id -> its certified optimal objective (a fresh dict)."""
    return dict(_load())


def optimal_objective(deployment_id: str) -> float:
    """The certified optimal objective of standard deployment ``deployment_id``.

    Raises:
        UnknownNameError: ``deployment_id`` is not a standard deployment id.
    """
    optima = _load()
    try:
        return optima[deployment_id]
    except (KeyError, TypeError):
        raise UnknownNameError(
            f"deployment_id ({deployment_id!r}) has no stored optimum; ids look like 'SA1/test/000' "
            f"({len(optima)} standard deployments are stored)."
        ) from None
