"""A fast on-policy learner core on the native vector env (``JointVectorEnv``): PPO with GAE.

One module per concept, CleanRL-style (each readable on its own):

- ``config``: ``PPOConfig`` (every setting, documented) and the per-budget presets;
- ``networks``: the running observation normaliser, the actor (a masked categorical head, and for
  the hybrid action a Beta head for the stage's time) and the critic;
- ``rollout``: the rollout buffer, GAE, and the batched collection (no per-env Python loop);
- ``train``: the run (rollouts, PPO updates, held-out evaluation, logs, checkpoints, exact resume);
- ``policy``: a competitor's ``Policy`` from a policy checkpoint.

Two competitors are configurations of it (``baselines.registry``), differing only as the paper's
adaptations differ: ``HPPO`` (``actions="hybrid"``: a masked categorical over the 2m joint actions
and a Beta time head, Fan et al.'s hybrid PPO) and ``PPO-Mask`` (``actions="discrete"``: the
masked categorical over Discrete(6m), joint action x time in {4, 6, 8}, the paper's DQN adapter).
"""

from baselines.ppo.config import PPOConfig, budget_config

__all__ = ["PPOConfig", "budget_config"]
