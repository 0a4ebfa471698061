"""The competitor registry: a plain dict from name to a ``Competitor``.

Every competitor shares one small interface; the leaderboard depends on nothing else.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from drone_charger_marl.episodes import Policy
from drone_charger_marl.errors import UnknownNameError

KINDS = ("oracle", "heuristic", "learned")


@dataclasses.dataclass(frozen=True)
class Competitor:
    """A named way to act on the two-agent env.

    ``make_policy(scenario, checkpoint)`` returns a fresh ``Policy``; learned competitors
    also give ``train``.
    """

    name: str
    kind: str
    version: str
    make_policy: Callable[[str, str | None], Policy]
    description: str = ""
    train: Callable[..., Any] | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind ({self.kind!r}) must be one of {KINDS}.")


def _grd(scenario: str, checkpoint: str | None) -> Policy:
    from baselines.grd import GRDPolicy

    return GRDPolicy()


COMPETITORS: dict[str, Competitor] = {
    "GRD": Competitor("GRD", "heuristic", "1.0", _grd, "Greedy scheduler of the paper (SPEC 6)."),
}


def get_competitor(name: str) -> Competitor:
    """The registered competitor ``name``; an unknown name lists the known ones."""
    try:
        return COMPETITORS[name]
    except KeyError:
        raise UnknownNameError(f"competitor ({name!r}) is not registered; known: {sorted(COMPETITORS)}.") from None
