"""Which standard deployments a training run learns on and which it evaluates on.

Training uses the ``train`` split only (the ``test`` split is the leaderboard's). The last
``eval_deployments`` train deployments are held out: the run's periodic evaluation, and the
choice of its best policy, use them; the agent never trains on them.
"""

from __future__ import annotations

from drone_charger_marl.deployment import Deployment
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.standard_set import load_deployments


def train_eval_split(scenario: str, eval_deployments: int) -> tuple[list[Deployment], list[Deployment]]:
    """(training deployments, held-out evaluation deployments) of ``scenario``'s train split."""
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
    return deps[:-eval_deployments], deps[-eval_deployments:]
