"""HPPO (Fan et al., 2019): PPO over a parameterised action space, for the joint hybrid action.

``config`` (hyperparameters), ``networks`` (masked categorical head over the 2m joint actions,
a Gaussian head with one time parameter per joint action, one shared critic), ``ppo`` (the
rollout buffer, GAE and the clipped update of both heads), ``train`` (the run: rollouts,
evaluation, checkpoints, resume) and ``policy`` (a competitor's Policy from a checkpoint).
"""
