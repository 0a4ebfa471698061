"""A learner's config for a leaderboard budget: the budget's lengths, then the caller's overrides.

Every learned competitor's ``budget_config`` builds its config here, so that a field the builder
sets from its own arguments (the step count, HaDMC's variant) or a field the config does not have
gets a ``ConfigError`` naming it, not Python's bare ``TypeError`` about keyword arguments.
``config_changes`` is the other way round: where a checkpoint's saved config is not the one its
budget builds (what ``Competitor.config_changes`` reports).
"""

from __future__ import annotations

import dataclasses
import json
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


RUN_SETTINGS = ("checkpoint_every", "device")
"""Config fields that say how a run is run, not what it learns: never a change of the method."""


def _plain(value: Any) -> Any:
    """``value`` as JSON gives it back (tuples become lists), so saved and built configs compare."""
    return json.loads(json.dumps(value))


def config_changes(trained: Mapping[str, Any], registered: Any) -> dict[str, tuple[Any, Any]]:
    """field -> (trained value, registered value) for each field of ``registered`` (the config a
    leaderboard budget runs, e.g. ``budget_config(...)``) that ``trained`` (the ``config`` dict a
    checkpoint holds) has otherwise: what ``dcmarl train --set`` changed, or another budget's
    lengths. ``RUN_SETTINGS`` are not compared (a learner whose submission records env options
    apart builds ``registered`` with them); a field the checkpoint lacks (written before the field
    existed) counts at the class's default, which is what that run ran."""
    cls = type(registered)
    defaults = {
        f.name: f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        for f in dataclasses.fields(cls)
        if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
    }
    changes: dict[str, tuple[Any, Any]] = {}
    for name, want in _plain(registered.to_dict()).items():
        if name in RUN_SETTINGS:
            continue
        got = _plain(trained[name] if name in trained else defaults.get(name))
        if got != want:
            changes[name] = (got, want)
    return changes


def checkpoint_config_changes(checkpoint: str, kind: str, registered: Any) -> dict[str, tuple[Any, Any]]:
    """``config_changes`` of the ``config`` saved in ``checkpoint`` (a checkpoint of ``kind``)."""
    from baselines.common.checkpoint import load_checkpoint

    return config_changes(load_checkpoint(checkpoint, (kind,))["config"], registered)
