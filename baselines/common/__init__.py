"""Machinery shared by the learned competitors that act in the joint view (HaDMC, HyAR, ...).

One concept per module: ``seeding`` (the one seeding block), ``device`` (cpu|cuda|auto),
``networks`` (MLPs, Kaiming init, twin critic), ``replay`` (uniform replay buffer),
``td3`` (the TD3 update: clipped target noise, twin critics, delayed actor updates),
``checkpoint`` (atomic save, safe load), ``logger`` (TensorBoard + CSV with namespaced
keys), ``evaluation`` (objective on held-out deployments), ``loop`` (the off-policy
training loop with periodic evaluation, checkpoints and resume), ``splits`` (train vs.
held-out deployments), ``time_map`` (normalised time u <-> observation/charging time) and
``joint_policy`` (a joint-view act function as a two-agent ``Policy``).
"""
