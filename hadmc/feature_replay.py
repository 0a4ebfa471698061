"""A replay buffer that keeps each stored state's decision features beside it.

With ``decision_features`` every network reads ``features(s)``, a fixed function of the state. A
plain replay makes every TD3 update compute it for its two batches (obs, next_obs): about a
quarter of the update at 40 PoIs (``benchmarks/feature_cost.py``). This buffer computes it once per
stored state instead, when the transition is stored, and serves the features as the batch's
``obs`` and ``next_obs``; the networks take them as they are (``DecisionFeatures.forward``). The
features are computed row by row (no op mixes rows), so a row's features are the same bits in a
batch of one as in a batch of 256: training is unchanged, only faster.

Checkpoints keep the raw states only (the plain buffer's format, so a run saved before this buffer
existed resumes); loading computes the features again.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.common.replay import ReplayBuffer
from hadmc.features import DecisionFeatures

_LOAD_CHUNK = 1024
"""States per feature computation when a checkpoint is loaded."""


class FeatureReplayBuffer(ReplayBuffer):
    """``ReplayBuffer`` whose samples carry ``features(s)`` and ``features(s')`` as obs and next_obs."""

    def __init__(self, capacity: int, obs_dim: int, action_dim: int, features: DecisionFeatures) -> None:
        super().__init__(capacity, obs_dim, action_dim)
        self.features = features
        self.obs_features = np.zeros((capacity, features.out_dim), dtype=np.float32)
        self.next_obs_features = np.zeros((capacity, features.out_dim), dtype=np.float32)

    def add(
        self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray, done: bool | float
    ) -> None:
        i = self.pos
        super().add(obs, action, reward, next_obs, done)
        # mid-episode, obs is the last transition's next_obs, and the agent has just acted on it
        self.obs_features[i] = self.features.of_state(self.obs[i])
        self.next_obs_features[i] = self.features.of_state(self.next_obs[i])

    def sampled(self) -> dict[str, np.ndarray]:
        return {**super().sampled(), "obs": self.obs_features, "next_obs": self.next_obs_features}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        for start in range(0, self.size, _LOAD_CHUNK):
            rows = slice(start, min(start + _LOAD_CHUNK, self.size))
            self.obs_features[rows] = self.features.of_states(self.obs[rows])
            self.next_obs_features[rows] = self.features.of_states(self.next_obs[rows])
