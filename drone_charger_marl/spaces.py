"""Action spaces, observation layout and action parsing shared by every view of the env."""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
from gymnasium import spaces

from drone_charger_marl.errors import InvalidActionError, InvalidActionTypeError
from drone_charger_marl.params import PhysicalParams

CLOCK_HIGH = 1e3
"""Upper bound of scaled clock features (far above any reachable value)."""


class HybridSpace(spaces.Tuple):
    """``Tuple(Discrete(k), Box(1,))`` whose ``sample(mask)`` also takes the env's mask.

    The env reports ``info["action_mask"]`` over the discrete part only (an int8 array);
    Gymnasium's ``Tuple.sample`` wants a tuple of masks. Accepting both lets PettingZoo's
    checkers (which sample with the info mask) and users share one mask format.
    """

    def sample(self, mask: Any = None, probability: Any = None) -> tuple[Any, ...]:  # type: ignore[override]
        if isinstance(mask, np.ndarray):
            mask = (mask, None)
        if isinstance(probability, np.ndarray):
            probability = (probability, None)
        return super().sample(mask=mask, probability=probability)


def hybrid_space(k: int, low: float, high: float) -> HybridSpace:
    return HybridSpace(
        (spaces.Discrete(k), spaces.Box(np.float32(low), np.float32(high), shape=(1,), dtype=np.float32))
    )


def drone_action_space(params: PhysicalParams) -> HybridSpace:
    """(a, tau): a = 0 charge, a = 1 observe the next PoI for tau (clipped to its range)."""
    return hybrid_space(2, params.tau_min, max(params.tau_max_choices))


def charger_action_space(m: int, params: PhysicalParams) -> HybridSpace:
    """(c_k, tau~): charging point to be at next, charging time if the drone comes."""
    return hybrid_space(m, 0.0, params.max_charge_time)


def parse_hybrid(action: Any, k: int, agent: str) -> tuple[int, float]:
    """Validate one hybrid action ``(discrete, continuous)``; return plain Python values.

    Accepted: a 2-tuple/list whose first item is an integer in [0, k) and whose second is a
    finite number or a 1-element array. Out-of-range continuous values are clipped later
    (SPEC 3); anything malformed raises, naming the agent and the value.
    """
    if type(action) is not tuple and not isinstance(action, (tuple, list)):
        if isinstance(action, np.ndarray) and action.shape == (2,):
            action = (action[0], action[1:])
        else:
            raise InvalidActionTypeError(
                f"action of {agent} ({_short(action)}) must be a tuple (discrete, continuous)."
            )
    if len(action) != 2:
        raise InvalidActionError(
            f"action of {agent} ({_short(action)}) must have 2 parts (discrete, continuous), got {len(action)}."
        )
    disc, cont = action
    if isinstance(disc, (bool, np.bool_)) or not isinstance(disc, (int, np.integer)):
        if (
            isinstance(disc, np.ndarray)
            and disc.shape in ((), (1,))
            and np.issubdtype(disc.dtype, np.integer)
        ):
            disc = disc.reshape(()).item()
        else:
            raise InvalidActionTypeError(
                f"discrete action of {agent} ({_short(disc)}) must be an integer in [0, {k})."
            )
    disc = int(disc)
    if not 0 <= disc < k:
        raise InvalidActionError(f"discrete action of {agent} ({_short(disc)}) must be in [0, {k}).")
    try:
        value = _continuous(cont, agent)
    except OverflowError:  # e.g. a Python int of 400 digits: beyond every float
        raise InvalidActionError(
            f"continuous action of {agent} ({_short(cont)}) must be finite (it is beyond the float range)."
        ) from None
    if not math.isfinite(value):
        raise InvalidActionError(f"continuous action of {agent} ({value}) must be finite.")
    return disc, value


def _short(value: Any, limit: int = 80) -> str:
    """``repr`` on one line, cut to ``limit`` characters, never raising (an int of 5,000 digits has
    no repr; a 2-D array's repr has newlines, and a refusal is one line)."""
    try:
        text = re.sub(r"\s*\n\s*", " ", repr(value))
    except (ValueError, RecursionError):
        return f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def as_array(value: Any, what: str) -> np.ndarray:
    """``np.asarray(value)``; a ragged or unconvertible value (``[1, [2]]``) is an
    ``InvalidActionError`` naming ``what`` (numpy would raise its own ``ValueError``)."""
    try:
        return np.asarray(value)
    except (ValueError, TypeError, OverflowError, RecursionError):
        raise InvalidActionError(
            f"{what} ({_short(value)}) must be a rectangular array of numbers."
        ) from None


def _continuous(cont: Any, agent: str) -> float:
    if type(cont) is np.ndarray and cont.shape == (1,) and cont.dtype.kind in "fiu":
        value = float(cont[0])
    elif isinstance(cont, (bool, np.bool_)):
        raise InvalidActionTypeError(f"continuous action of {agent} ({_short(cont)}) must be a number.")
    elif isinstance(cont, (int, float, np.integer, np.floating)):
        value = float(cont)
    elif isinstance(cont, (np.ndarray, list, tuple)):
        arr = as_array(cont, f"continuous action of {agent}")
        if arr.shape not in ((), (1,)):
            raise InvalidActionError(
                f"continuous action of {agent} ({_short(cont)}) must have shape (1,), got {arr.shape}."
            )
        if arr.dtype.kind not in "fiu":
            raise InvalidActionTypeError(f"continuous action of {agent} ({_short(cont)}) must be numeric.")
        value = float(arr.reshape(()))
    else:
        raise InvalidActionTypeError(
            f"continuous action of {agent} ({_short(cont)}) must be a number or a shape-(1,) array."
        )
    return value
