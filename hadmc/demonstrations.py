"""Demonstrations for HaDMC's learner option ``demonstrations`` (not the paper's).

A demonstrator (a non-learned scheduler that reads the simulator) plays one episode on each
training deployment. Each of its joint actions (a_dis, time) is written in HaDMC's latent
space, z = tanh(q[a_dis]) and x the encoder's code of (a_emb, u) in the box x maps onto, and
the env then executes what that latent decodes to (with the agent's mask options), so every
stored transition is one the policy could have made. The transitions go to a buffer of their
own that TD3 samples beside the replay (``TD3.update(batch, demo)``): the critic learns from
both, the actor's loss adds TD3+BC's cloning term. The decoder is fixed after pre-training,
so the stored latents keep their meaning for the whole run.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from baselines.common.loop import LoopConfig, step_and_store
from baselines.common.replay import NStepWriter, ReplayBuffer
from baselines.grd import grd_stage
from baselines.grd_ed import early_dispatch_decision
from drone_charger_marl import constants as C
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import JointEnv, stage_as_joint
from drone_charger_marl.simulator import Simulator
from hadmc.agent import HaDMCAgent

DEMONSTRATORS: dict[str, Callable[[Simulator], tuple[int, float] | None]] = {}
"""Name -> the demonstrator's joint action (a_dis, time) in the simulator's state, or None when
it gives up there."""


def _grd_ed(sim: Simulator) -> tuple[int, float] | None:
    decision = early_dispatch_decision(sim)
    if decision is None:
        return None
    return stage_as_joint(*grd_stage(sim, decision), sim.m)


DEMONSTRATORS["GRD-ED"] = _grd_ed


def demonstration_capacity(deployments: Sequence[Deployment]) -> int:
    """Room for one whole episode (at most the truncation limit of stages) per deployment."""
    return sum(C.TRUNCATION_FACTOR * (d.n + 1) for d in deployments)


def collect_demonstrations(
    name: str, agent: HaDMCAgent, env: JointEnv, deployments: Sequence[Deployment], loop_cfg: LoopConfig
) -> tuple[ReplayBuffer, dict[str, float]]:
    """One demonstrated episode per deployment, stored as the loop stores its own transitions.

    Returns the buffer and ``charts/demo_*`` scalars (mean objective and success of the episodes as
    played through the decoder, and how often the decoded joint action was the demonstrator's).
    An episode where the demonstrator gives up ends there; its stages so far are kept (the last
    ones bootstrap from where it gave up), so the buffer holds one transition per env step taken.
    """
    if name not in DEMONSTRATORS:
        raise ConfigError(f"demonstrations ({name!r}) must be one of {sorted(DEMONSTRATORS)}.")
    choose = DEMONSTRATORS[name]
    buffer = agent.new_replay(demonstration_capacity(deployments))
    writer = NStepWriter(buffer, loop_cfg.n_step, loop_cfg.gamma)
    objectives, successes, agree, stages = [], [], 0, 0
    for d in deployments:
        obs, info = env.reset(options={"deployment": d})
        metrics = None
        while metrics is None:
            choice = choose(env.sim)
            if choice is None:
                writer.flush(obs)
                metrics = {"objective": 0.0, "success": False}
                break
            latent = agent.latent_of(*choice)
            env_action = agent.to_env_action(latent, info["action_mask"], obs, "demo")
            agree += int(env_action[0] == choice[0])
            stages += 1
            obs, _, term, trunc, info = step_and_store(env, loop_cfg, writer, obs, env_action, latent)
            if term or trunc:
                metrics = info["metrics"]
        objectives.append(metrics["objective"])
        successes.append(float(metrics["success"]))
    scalars = {
        "charts/demo_objective": float(np.mean(objectives)),
        "charts/demo_success_rate": float(np.mean(successes)),
        "charts/demo_decoded_as_demonstrated": agree / max(stages, 1),
        "charts/demo_transitions": float(len(buffer)),
    }
    return buffer, scalars
