"""Gymnasium registrations, all in one place."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

JOINT_ID = "drone_charger_marl/Joint-v1"
JOINT_DISCRETE_ID = "drone_charger_marl/JointDiscrete-v1"
JOINT_BOX_ID = "drone_charger_marl/JointBox-v1"


def register_envs() -> None:
    if JOINT_ID not in registry:
        register(
            id=JOINT_ID,
            entry_point="drone_charger_marl.joint:JointEnv",
            vector_entry_point="drone_charger_marl.vector:JointVectorEnv",
        )
    if JOINT_DISCRETE_ID not in registry:
        register(
            id=JOINT_DISCRETE_ID,
            entry_point="drone_charger_marl.joint:make_joint_discrete",
            vector_entry_point="drone_charger_marl.vector:JointDiscreteVectorEnv",
        )
    if JOINT_BOX_ID not in registry:
        register(
            id=JOINT_BOX_ID,
            entry_point="drone_charger_marl.joint:make_joint_box",
            vector_entry_point="drone_charger_marl.vector:JointBoxVectorEnv",
        )
