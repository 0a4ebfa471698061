"""Checks of config fields shared by the learners' frozen configs (HaDMC, HyAR, the SB3 baselines,
the TD3 core, the off-policy loop).

Each check raises a one-line ``ConfigError`` naming the field, its value and what is allowed; one
message per kind of check, so that every config words the same rule the same way. Booleans are
not numbers here (``True`` is refused where an integer or a float is asked for).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from drone_charger_marl.errors import ConfigError


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def positive_int(name: str, value: Any) -> None:
    """``value`` is an integer >= 1 ("must be a positive integer")."""
    if not _is_int(value) or value < 1:
        raise ConfigError(f"{name} ({value!r}) must be a positive integer.")


def int_at_least(name: str, value: Any, least: int) -> None:
    """``value`` is an integer >= ``least`` ("must be an integer >= least")."""
    if not _is_int(value) or value < least:
        raise ConfigError(f"{name} ({value!r}) must be an integer >= {least}.")


def widths(name: str, value: Any) -> None:
    """``value`` is a non-empty tuple of positive integers (hidden-layer widths)."""
    if not isinstance(value, tuple) or not value or not all(_is_int(w) and w > 0 for w in value):
        raise ConfigError(f"{name} ({value!r}) must be a non-empty tuple of positive integers.")


def unit_interval(name: str, value: Any, closed_low: bool = False) -> None:
    """``value`` is a number in (0, 1] (``closed_low``: [0, 1])."""
    ok = _is_number(value) and ((0 <= value <= 1) if closed_low else (0 < value <= 1))
    if not ok:
        raise ConfigError(f"{name} ({value!r}) must be in {'[0' if closed_low else '(0'}, 1].")


def open_unit_interval(name: str, value: Any, why: str = "") -> None:
    """``value`` is a number in (0, 1); ``why`` is appended to the message (e.g. "the paper's range")."""
    if not _is_number(value) or not 0 < value < 1:
        raise ConfigError(f"{name} ({value!r}) must be in (0, 1){f' ({why})' if why else ''}.")


def non_negative(name: str, value: Any, number: bool = False) -> None:
    """``value`` is a number >= 0 (``number``: the message says "a number >= 0")."""
    if not _is_number(value) or value < 0:
        raise ConfigError(f"{name} ({value!r}) must be {'a number ' if number else ''}>= 0.")


def percentile(name: str, value: Any) -> None:
    """``value`` is a percentile p in [0, 50) (the box [p, 100 - p] is non-empty)."""
    if not _is_number(value) or not 0 <= value < 50:
        raise ConfigError(f"{name} ({value!r}) must be in [0, 50).")


def boolean(name: str, value: Any) -> None:
    """``value`` is True or False."""
    if not isinstance(value, bool):
        raise ConfigError(f"{name} ({value!r}) must be a bool.")


def one_of(name: str, value: Any, allowed: Iterable[Any]) -> None:
    """``value`` is one of ``allowed`` (the message lists them)."""
    allowed = tuple(allowed)
    if value not in allowed:
        raise ConfigError(f"{name} ({value!r}) must be one of {allowed}.")


def fields(config: Any, names: Iterable[str], check: Any, *args: Any) -> None:
    """``check(name, getattr(config, name), *args)`` for each of ``names``."""
    for name in names:
        check(name, getattr(config, name), *args)


def without_retired(values: dict[str, Any], retired: Mapping[str, Any], what: str) -> dict[str, Any]:
    """A saved config's ``values`` without the ``retired`` fields (deleted because no registered
    competitor used their other values: field -> the one value every saved config holds); another
    value of one is refused, naming it, as the code that ran it is gone. ``what``: the config's name."""
    out = dict(values)
    for name, kept in retired.items():
        if name in out and out.pop(name) != kept:
            raise ConfigError(
                f"{what} config field {name} ({values[name]!r}) was deleted: only {kept!r}, what every "
                "registered competitor ran, is still built."
            )
    return out
