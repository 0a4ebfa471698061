"""HyAR (Li et al., ICLR 2022): TD3 in a learned latent space of the joint hybrid action.

``config`` (hyperparameters), ``representation`` (embedding table for the 2m joint discrete
actions + conditional VAE for the time, conditioned on the state and the discrete embedding,
with a dynamics-prediction head), ``agent`` (latent TD3 on the shared core in
``baselines.common.td3``, the latent-range constraint and the representation-shift
relabelling), ``train`` (the run on the shared off-policy loop) and ``policy`` (a
competitor's Policy from a checkpoint).
"""
