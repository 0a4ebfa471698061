"""Uniform experience replay of fixed capacity (a ring buffer of numpy arrays)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from baselines.common import validate
from drone_charger_marl.errors import CheckpointError, ConfigError

FIELDS = ("obs", "action", "reward", "next_obs", "done")


class ReplayBuffer:
    """Transitions ``(s, a, r, s', done)``; the oldest is overwritten once full.

    ``done`` is 1 only for a true termination (success or failure), never for a truncation,
    so that truncated episodes still bootstrap.
    """

    def __init__(self, capacity: int, obs_dim: int, action_dim: int) -> None:
        validate.positive_int("capacity", capacity)
        self.capacity = capacity
        self.obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.action = np.zeros((capacity, action_dim), dtype=np.float32)
        self.reward = np.zeros((capacity, 1), dtype=np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.done = np.zeros((capacity, 1), dtype=np.float32)
        self.pos = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(
        self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray, done: bool | float
    ) -> None:
        i = self.pos
        self.obs[i] = obs
        self.action[i] = action
        self.reward[i, 0] = reward
        self.next_obs[i] = next_obs
        self.done[i, 0] = float(done)
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def add_batch(
        self, obs: np.ndarray, action: np.ndarray, reward: np.ndarray, next_obs: np.ndarray, done: np.ndarray
    ) -> None:
        """B transitions at once (rows in order, as B calls of ``add``): one vector-env step."""
        b = len(reward)
        if b > self.capacity:
            raise ConfigError(
                f"a batch of {b} transitions does not fit a replay of capacity {self.capacity}."
            )
        idx = (self.pos + np.arange(b)) % self.capacity
        self.obs[idx] = obs
        self.action[idx] = action
        self.reward[idx, 0] = reward
        self.next_obs[idx] = next_obs
        self.done[idx, 0] = done
        self.pos = int((self.pos + b) % self.capacity)
        self.size = min(self.size + b, self.capacity)

    def sample(
        self, batch_size: int, rng: np.random.Generator, device: torch.device
    ) -> dict[str, torch.Tensor]:
        """A uniform mini-batch (with replacement) as tensors on ``device``."""
        if self.size == 0:
            raise ConfigError("cannot sample from an empty replay buffer.")
        idx = rng.integers(0, self.size, size=batch_size)
        return {name: torch.from_numpy(array[idx]).to(device) for name, array in self.sampled().items()}

    def sampled(self) -> dict[str, np.ndarray]:
        """The arrays ``sample`` reads, by field."""
        return {name: getattr(self, name) for name in FIELDS}

    def state_dict(self) -> dict[str, Any]:
        """The filled part only, as tensors (loads with ``weights_only=True``)."""
        n = self.size
        state: dict[str, Any] = {name: torch.from_numpy(getattr(self, name)[:n].copy()) for name in FIELDS}
        state.update(pos=self.pos, size=n, capacity=self.capacity)
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state.get("capacity") != self.capacity:
            raise CheckpointError(
                f"replay capacity in the checkpoint ({state.get('capacity')!r}) differs from this run's "
                f"({self.capacity}); resume with the same configuration."
            )
        n = int(state["size"])
        for name in FIELDS:
            arr = state[name].numpy()
            if arr.shape[1:] != getattr(self, name).shape[1:]:
                raise CheckpointError(
                    f"replay field {name!r} has shape {tuple(arr.shape)} in the checkpoint; this run needs "
                    f"(*, {getattr(self, name).shape[1]})."
                )
            getattr(self, name)[:n] = arr
        self.size = n
        self.pos = int(state["pos"])
