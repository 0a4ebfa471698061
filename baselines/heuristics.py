"""The hand-written competitors GRD and GRD-ED and the certified optimum OPT, as ``Competitor``s.

Their policies are imported when one is made, not when the list is built, so listing the
competitors (``dcmarl --help``, the registry) loads no solver.
"""

from __future__ import annotations

from drone_charger_marl.episodes import Policy
from drone_charger_marl.protocol import Competitor


def grd_policy(scenario: str, checkpoint: str | None) -> Policy:
    from baselines.grd import GRDPolicy

    return GRDPolicy()


def opt_policy(scenario: str, checkpoint: str | None) -> Policy:
    from baselines.optimal import OPTPolicy

    return OPTPolicy()


def grd_ed_policy(scenario: str, checkpoint: str | None) -> Policy:
    from baselines.grd_ed import GRDEDPolicy

    return GRDEDPolicy()


def competitors() -> list[Competitor]:
    """GRD, OPT and GRD-ED, in the leaderboard's registration order."""
    return [
        Competitor(
            "GRD",
            "heuristic",
            "1.0",
            grd_policy,
            "Greedy scheduler of the paper (SPEC 6).",
            knowledge="rules",
        ),
        Competitor(
            "OPT",
            "oracle",
            "1.0",
            opt_policy,
            "Certified optimum: Dinkelbach on an exact leg DP (docs/optimal.md).",
            knowledge="oracle",
        ),
        Competitor(
            "GRD-ED",
            "heuristic",
            "1.0",
            grd_ed_policy,
            "GRD's route, charger dispatched right after each charge.",
            knowledge="rules",
        ),
    ]
