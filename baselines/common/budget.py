"""A learner's config for a leaderboard budget: the budget's lengths, then the caller's overrides.

Every learned competitor's ``budget_config`` builds its config here, so that a field the builder
sets from its own arguments (the step count, HaDMC's variant) or a field the config does not have
gets a ``ConfigError`` naming it, not Python's bare ``TypeError`` about keyword arguments.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, TypeVar

from drone_charger_marl.errors import ConfigError

C = TypeVar("C")


def config_for_budget(
    cls: type[C],
    arguments: Mapping[str, tuple[str, Any]],
    lengths: Mapping[str, Any],
    overrides: Mapping[str, Any],
) -> C:
    """``cls(**set_from_arguments, **{**lengths, **overrides})``.

    ``arguments``: config field -> (the builder's argument it comes from, its value), e.g.
    ``{"total_steps": ("env_steps", 40000)}``. ``lengths``: the budget's own settings, which
    ``overrides`` may replace; an override of a field in ``arguments``, or of no field, is refused.
    """
    known = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ConfigError(f"overrides {unknown}: {cls.__name__} has no such field; known: {sorted(known)}.")
    for name in sorted(set(overrides) & set(arguments)):
        arg, value = arguments[name]
        raise ConfigError(
            f"{name} ({overrides[name]!r}) is budget_config's {arg} argument ({value!r} here); "
            f"pass {arg}={overrides[name]!r} instead of overriding {name}."
        )
    return cls(**{name: value for name, (_, value) in arguments.items()}, **{**lengths, **overrides})
