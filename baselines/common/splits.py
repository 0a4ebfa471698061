"""Which deployments a training run learns on and which it evaluates on.

Training never sees the ``test`` split (the leaderboard's). The last ``eval_deployments``
deployments of the standard ``train`` split are held out: the run's periodic evaluation, and the
choice of its best policy, use them; the agent never trains on them. Where the training
deployments come from is one public option, the same for every learner (SPEC v1.1
``train_distribution``):

- ``"split"`` (the default): the other deployments of the standard train split;
- ``"generator"``: ``generator_deployments`` fresh deployments of the scenario's own generator,
  seeds disjoint from the standard set's (``standard_set.generator_deployments``); the held-out
  deployments stay the same, so the choice of policy.pt is made as with ``"split"``.
"""

from __future__ import annotations

from drone_charger_marl.constants import TRAIN_DISTRIBUTIONS
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.standard_set import generator_deployments as draw_generator
from drone_charger_marl.standard_set import load_deployments

GENERATOR_DEPLOYMENTS = 4_000
"""Default size of a ``"generator"`` training set: the size issue 32's probe trained SA4 on (its
report: better generalisation than on the 100 train deployments at the same 8e6 steps)."""


def train_eval_split(
    scenario: str,
    eval_deployments: int,
    train_distribution: str = "split",
    generator_deployments: int = GENERATOR_DEPLOYMENTS,
) -> tuple[list[Deployment], list[Deployment]]:
    """(training deployments, held-out evaluation deployments) of ``scenario``."""
    deps = load_deployments(scenario, "train")
    if (
        isinstance(eval_deployments, bool)
        or not isinstance(eval_deployments, int)
        or not (1 <= eval_deployments < len(deps))
    ):
        raise ConfigError(
            f"eval_deployments ({eval_deployments!r}) must be an integer in [1, {len(deps) - 1}] "
            f"(scenario {scenario} has {len(deps)} train deployments)."
        )
    if train_distribution not in TRAIN_DISTRIBUTIONS:
        raise ConfigError(
            f"train_distribution ({train_distribution!r}) must be one of {list(TRAIN_DISTRIBUTIONS)}."
        )
    held_out = deps[-eval_deployments:]
    if train_distribution == "generator":
        if (
            isinstance(generator_deployments, bool)
            or not isinstance(generator_deployments, int)
            or generator_deployments < 1
        ):
            raise ConfigError(
                f"generator_deployments ({generator_deployments!r}) must be a positive integer."
            )
        return draw_generator(scenario, generator_deployments), held_out
    return deps[:-eval_deployments], held_out
