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
from drone_charger_marl.standard_set import get_deployment, load_deployment_file, load_deployments

register_envs()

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
