"""Versioned entry point of the environment (PettingZoo style): ``drone_charger_v1``.

Bump the suffix when dynamics, observations or rewards change.
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils import conversions

from drone_charger_marl.env import DroneChargerParallelEnv


def parallel_env(**kwargs: Any) -> DroneChargerParallelEnv:
    """The two-agent ParallelEnv (see ``DroneChargerParallelEnv`` for its manual)."""
    return DroneChargerParallelEnv(**kwargs)


def raw_env(**kwargs: Any) -> Any:
    """The AEC view of the ParallelEnv, without PettingZoo's order-enforcing wrapper."""
    return conversions.parallel_to_aec_wrapper(parallel_env(**kwargs))


def env(**kwargs: Any) -> Any:
    """The AEC view (agents act in turn: drone, then charger), order-enforced."""
    return conversions.parallel_to_aec(parallel_env(**kwargs))


__all__ = ["env", "parallel_env", "raw_env"]
