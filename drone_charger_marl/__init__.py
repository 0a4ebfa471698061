"""drone-charger-marl: a drone and a mobile charger, a hybrid-action MARL benchmark.

Public API (SPEC 8): ``SCENARIOS``, ``load_deployments``, ``Deployment``, ``parallel_env``,
``env``, and the Gymnasium id ``drone_charger_marl/Joint-v1``.
"""

from drone_charger_marl.constants import SCENARIOS, SPEC_VERSION, SPLITS
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.drone_charger_v1 import env, parallel_env, raw_env
from drone_charger_marl.env import AGENTS, CHARGER, DRONE, DroneChargerParallelEnv
from drone_charger_marl.generation import generate_deployment, is_feasible
from drone_charger_marl.params import PhysicalParams
from drone_charger_marl.registration import JOINT_BOX_ID, JOINT_DISCRETE_ID, JOINT_ID, register_envs
from drone_charger_marl.reward import RewardConfig

register_envs()

_LAZY = {"get_deployment", "load_deployment_file", "load_deployments"}
"""From ``standard_set``, imported on first use (PEP 562): importing the package does not load that
module, so ``python -m drone_charger_marl.standard_set --check`` runs without runpy's RuntimeWarning."""


def __getattr__(name: str) -> object:
    if name in _LAZY:
        from drone_charger_marl import standard_set

        return getattr(standard_set, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__version__ = "0.1.0"

__all__ = [
    "AGENTS",
    "CHARGER",
    "DRONE",
    "JOINT_BOX_ID",
    "JOINT_DISCRETE_ID",
    "JOINT_ID",
    "SCENARIOS",
    "SPEC_VERSION",
    "SPLITS",
    "Deployment",
    "DroneChargerParallelEnv",
    "PhysicalParams",
    "RewardConfig",
    "env",
    "generate_deployment",
    "get_deployment",
    "is_feasible",
    "load_deployment_file",
    "load_deployments",
    "parallel_env",
    "raw_env",
]
