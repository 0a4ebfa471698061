"""Machinery shared by the TD3-based learned competitors (HaDMC now, HyAR and others later).

One concept per module: ``seeding`` (the one seeding block), ``device`` (cpu|cuda|auto),
``networks`` (MLPs, Kaiming init, twin critic), ``replay`` (uniform replay buffer),
``td3`` (the TD3 update: clipped target noise, twin critics, delayed actor updates),
``checkpoint`` (atomic save, safe load), ``logger`` (TensorBoard + CSV with namespaced
keys), ``evaluation`` (objective on held-out deployments) and ``loop`` (the off-policy
training loop with periodic evaluation, checkpoints and resume).
"""
