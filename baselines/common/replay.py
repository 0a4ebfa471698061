"""Uniform experience replay of fixed capacity (a ring buffer of numpy arrays)."""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
import torch

from drone_charger_marl.errors import CheckpointError, ConfigError

FIELDS = ("obs", "action", "reward", "next_obs", "done")


class ReplayBuffer:
    """Transitions ``(s, a, r, s', done)``; the oldest is overwritten once full.

    ``done`` is 1 only for a true termination (success or failure), never for a truncation,
    so that truncated episodes still bootstrap (unless the loop's ``truncation_as_failure``
    stores a truncation as a failure).
    """

    def __init__(self, capacity: int, obs_dim: int, action_dim: int) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity <= 0:
            raise ConfigError(f"capacity ({capacity!r}) must be a positive integer.")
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

    def sample(
        self, batch_size: int, rng: np.random.Generator, device: torch.device
    ) -> dict[str, torch.Tensor]:
        """A uniform mini-batch (with replacement) as tensors on ``device``."""
        if self.size == 0:
            raise ConfigError("cannot sample from an empty replay buffer.")
        idx = rng.integers(0, self.size, size=batch_size)
        return {name: torch.from_numpy(array[idx]).to(device) for name, array in self.sampled().items()}

    def sampled(self) -> dict[str, np.ndarray]:
        """The arrays ``sample`` reads, by field: the stored ones (a subclass may serve a field
        through another array, as ``hadmc.feature_replay`` serves states as their features)."""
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


class NStepWriter:
    """Writes n-step transitions into a ``ReplayBuffer`` that a one-step TD learner reads unchanged.

    Stage t is stored as (s_t, a_t, sum_{i<k} gamma^i r_{t+i}, s_{t+k}, d) with k = n, or fewer at
    the episode's end. The learner's target r + gamma (1 - d) Q(s') then needs
    gamma (1 - d) = gamma^k (1 - done), so the stored d is 1 - gamma^(k-1) (1 - done): for n = 1 it
    is the done flag itself, and a termination (d = 1) never bootstraps. A sparse reward (paid only
    at the end) then reaches the value of a state n stages earlier in one update instead of n.
    """

    def __init__(self, replay: ReplayBuffer, n: int, gamma: float) -> None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(f"n_step ({n!r}) must be a positive integer.")
        self.replay, self.n, self.gamma = replay, n, float(gamma)
        self.pending: deque[tuple[np.ndarray, np.ndarray, float]] = deque()

    def add(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: float,
        next_obs: np.ndarray,
        done: bool,
        episode_end: bool,
    ) -> None:
        """One stage; ``episode_end`` (termination or truncation) flushes the shorter tails."""
        self.pending.append((np.array(obs, copy=True), np.array(action, copy=True), float(reward)))
        if len(self.pending) == self.n:
            self._write_first(next_obs, done)
        if episode_end:
            while self.pending:
                self._write_first(next_obs, done)

    def flush(self, next_obs: np.ndarray) -> None:
        """End the episode here without a termination: the pending stages bootstrap from ``next_obs``."""
        while self.pending:
            self._write_first(next_obs, False)

    def _write_first(self, next_obs: np.ndarray, done: bool) -> None:
        k = len(self.pending)
        ret = sum(self.gamma**i * r for i, (_, _, r) in enumerate(self.pending))
        obs, action, _ = self.pending.popleft()
        bootstrap = 0.0 if done else self.gamma ** (k - 1)
        self.replay.add(obs, action, ret, next_obs, 1.0 - bootstrap)
