"""Rollouts on ``JointVectorEnv``: the buffer, GAE, and the batched collection.

A rollout is ``rows`` steps of all B envs, stored as (rows, B) arrays: one batched policy forward
pass and one ``JointVectorEnv.step`` per row, no Python loop over envs. Episodes run across
rollout boundaries (the env state stays where it is). An env whose episode ends is reset at once
(``reset(options={"reset_mask": ended})``: SAME_STEP, so no stepped slot is wasted on the
vector env's NEXT_STEP autoreset; the deployment is the one that autoreset would have drawn).

Bootstrapping (``gae``): a step's successor value is V of the next row's observation; at a
time-limit truncation it is V of the final observation (taken before the reset); at a
termination there is none; the last row bootstraps from V of the observation after it.

The run's last row may be partial: to end at exactly the budget, only the first ``r < B`` envs
take it (stepped by a ``JointVectorEnv`` of r envs loaded with their state; the test counts
``num_envs`` stages a ``step``). The other envs' previous row is then a cut (bootstrapped from
V of the observation they stopped at), and their slot in the last row is marked invalid.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch

from baselines.ppo.agent import PPOAgent
from baselines.ppo.networks import ActionLayout
from drone_charger_marl.vector import JointVectorEnv


def gae(
    reward: torch.Tensor,
    value: torch.Tensor,
    next_value: torch.Tensor,
    terminated: torch.Tensor,
    ended: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """GAE advantages and returns of (T, B) arrays.

    ``next_value[t]``: V of the state after step t in the same episode (ignored where
    ``terminated[t]``); ``ended[t]``: the episode does not continue into row t + 1 (terminated,
    truncated or cut). The last row is always an end. Returns (advantages, advantages + value)."""
    rows = reward.shape[0]
    adv = torch.zeros_like(value)
    running = torch.zeros_like(value[0])
    alive = (~terminated).to(value.dtype)
    carry = (~ended).to(value.dtype)
    for t in range(rows - 1, -1, -1):
        delta = reward[t] + gamma * next_value[t] * alive[t] - value[t]
        running = delta + (gamma * lam * carry[t] * running if t < rows - 1 else 0.0)
        adv[t] = running
    return adv, adv + value


class RolloutBuffer:
    """(rows, B) storage of one rollout, on the agent's device."""

    FIELDS = ("k", "logp_k", "value", "reward", "terminated", "truncated", "ended", "valid", "bootstrap")

    def __init__(
        self, rows: int, num_envs: int, obs_dim: int, layout: ActionLayout, device: torch.device
    ) -> None:
        self.rows, self.num_envs = rows, num_envs
        shape = (rows, num_envs)
        f32 = dict(dtype=torch.float32, device=device)
        self.obs = torch.zeros((*shape, obs_dim), **f32)
        self.mask = torch.ones((*shape, layout.num_choices), dtype=torch.bool, device=device)
        self.k = torch.zeros(shape, dtype=torch.long, device=device)
        self.u = torch.zeros(shape, **f32) if layout.hybrid else None
        self.logp_u = torch.zeros(shape, **f32) if layout.hybrid else None
        for name in ("logp_k", "value", "reward", "bootstrap"):
            setattr(self, name, torch.zeros(shape, **f32))
        for name in ("terminated", "truncated", "ended", "valid"):
            setattr(self, name, torch.zeros(shape, dtype=torch.bool, device=device))
        self.last_value = torch.zeros(num_envs, **f32)
        self.used = 0
        """Rows of the current rollout."""

    def flat(self, gamma: float, lam: float) -> dict[str, torch.Tensor | None]:
        """The rollout's valid samples as flat tensors, with GAE advantages and returns."""
        t = self.used
        value = self.value[:t]
        next_value = torch.cat([value[1:], self.last_value[None]])
        truncated = self.truncated[:t] & ~self.terminated[:t]
        next_value = torch.where(truncated, self.bootstrap[:t], next_value)
        adv, returns = gae(
            self.reward[:t], value, next_value, self.terminated[:t], self.ended[:t], gamma, lam
        )
        valid = self.valid[:t].reshape(-1)

        def take(x: torch.Tensor | None) -> torch.Tensor | None:
            return None if x is None else x[:t].reshape(t * self.num_envs, *x.shape[2:])[valid]

        out = {
            "obs": take(self.obs),
            "mask": take(self.mask),
            "k": take(self.k),
            "logp_k": take(self.logp_k),
            "u": take(self.u),
            "logp_u": take(self.logp_u),
            "advantage": adv.reshape(-1)[valid],
            "returns": returns.reshape(-1)[valid],
        }
        return out


@dataclasses.dataclass
class EpisodeStats:
    """Episodes that ended during a rollout (env return unscaled)."""

    returns: list[np.ndarray] = dataclasses.field(default_factory=list)
    lengths: list[np.ndarray] = dataclasses.field(default_factory=list)
    objectives: list[np.ndarray] = dataclasses.field(default_factory=list)
    successes: list[np.ndarray] = dataclasses.field(default_factory=list)

    def scalars(self) -> dict[str, float]:
        if not self.returns:
            return {"charts/episodes": 0.0}
        cat = np.concatenate
        return {
            "charts/episodes": float(len(cat(self.returns))),
            "charts/episodic_return": float(cat(self.returns).mean()),
            "charts/episode_length": float(cat(self.lengths).mean()),
            "charts/objective": float(cat(self.objectives).mean()),
            "charts/success": float(cat(self.successes).mean()),
        }


class Collector:
    """Steps ``venv`` with the agent's sampled actions; holds the observation, mask and running
    episode sums between rollouts (all part of a checkpoint)."""

    def __init__(self, venv: JointVectorEnv, agent: PPOAgent, reward_scale: float) -> None:
        self.venv, self.agent, self.layout = venv, agent, agent.layout
        self.reward_scale = reward_scale
        b = venv.num_envs
        self.ep_return = np.zeros(b)
        self.ep_length = np.zeros(b, dtype=np.int64)
        self.obs: np.ndarray | None = None
        self.mask: np.ndarray | None = None

    def start(self, seed: int) -> None:
        """Reset every env (env i's deployment draws seeded ``seed + i``)."""
        self.venv.reset(seed=seed)
        self._observe()

    def _observe(self) -> None:
        self.obs = self.venv.sim.obs.copy()
        self.mask = self.venv.action_masks()

    def collect(
        self, buf: RolloutBuffer, rows: int, last_envs: int, rng: np.random.Generator
    ) -> tuple[int, EpisodeStats]:
        """Fill ``rows`` rows of ``buf``; the last one steps only the first ``last_envs`` envs.
        Returns the env steps taken and the episodes that ended."""
        b = self.venv.num_envs
        stats = EpisodeStats()
        buf.used = rows
        taken = 0
        for t in range(rows):
            width = b if t < rows - 1 else last_envs
            taken += self._row(buf, t, width, rng, stats)
        # V of the observation after the last row (where an episode goes on, the GAE bootstrap)
        buf.last_value.copy_(self.agent.value(self.obs))
        return taken, stats

    def _row(
        self, buf: RolloutBuffer, t: int, width: int, rng: np.random.Generator, stats: EpisodeStats
    ) -> int:
        agent, b = self.agent, self.venv.num_envs
        s = agent.sample(self.obs, self.mask, rng)
        buf.obs[t] = s["obs"]
        if s["mask"] is not None:
            buf.mask[t] = s["mask"]
        buf.k[t], buf.logp_k[t], buf.value[t] = s["k"], s["logp_k"], s["value"]
        if buf.u is not None:
            buf.u[t], buf.logp_u[t] = s["u"], s["logp_u"]
        a_dis, times = self.layout.to_env(s["k_np"], s["u_np"])
        if width == b:
            env = self.venv
        else:  # the budget's last row: only the first `width` envs step (see the module docstring)
            env = JointVectorEnv(
                num_envs=width,
                deployments=self.venv.deployments,
                reward_config=self.venv.sim.reward_cfg,
                observation=self.venv.observation,
            )
            if env.sim.reward_cfg.kind == "rate":
                env.set_rate(self.venv.rate)
            env.load_state_dict(self.venv.state_dict(range(width)))
            a_dis, times = a_dis[:width], times[:width]
        obs, reward, term, trunc, info = env.step((a_dis, times))
        ended = term | trunc
        bootstrap = np.zeros(width, dtype=np.float32)
        cut = trunc & ~term
        if cut.any():
            bootstrap[cut] = agent.value(obs[cut]).cpu().numpy()
        pad = b - width
        valid = np.concatenate([np.ones(width, dtype=bool), np.zeros(pad, dtype=bool)])

        def full(x: np.ndarray, fill: Any = 0) -> np.ndarray:
            return x if pad == 0 else np.concatenate([x, np.full(pad, fill, dtype=x.dtype)])

        device = buf.reward.device
        buf.reward[t] = torch.as_tensor(full(reward * self.reward_scale).astype(np.float32), device=device)
        buf.terminated[t] = torch.as_tensor(full(term, False), device=device)
        buf.truncated[t] = torch.as_tensor(full(trunc, False), device=device)
        buf.ended[t] = torch.as_tensor(full(ended, True), device=device)
        buf.valid[t] = torch.as_tensor(valid, device=device)
        buf.bootstrap[t] = torch.as_tensor(full(bootstrap), device=device)
        if pad and t > 0:  # the envs that stop here end their part of the rollout on the previous row
            buf.ended[t - 1, width:] = True
        self.ep_return[:width] += reward
        self.ep_length[:width] += 1
        if ended.any():
            metrics = info["metrics"]
            stats.returns.append(self.ep_return[:width][ended].copy())
            stats.lengths.append(self.ep_length[:width][ended].copy())
            stats.objectives.append(np.asarray(metrics["objective"][ended], dtype=np.float64))
            stats.successes.append(np.asarray(metrics["success"][ended], dtype=np.float64))
            self.ep_return[:width][ended] = 0.0
            self.ep_length[:width][ended] = 0
            env.reset(options={"reset_mask": ended})
        if width == b:
            self._observe()
        else:
            self.obs[:width] = env.sim.obs
            self.mask[:width] = env.action_masks()
        return width

    # ------------------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        """The env state (episodes in progress included) and the episode sums, as tensors/plain values."""
        return {
            "env": _tensors(self.venv.state_dict()),
            "ep_return": torch.from_numpy(self.ep_return.copy()),
            "ep_length": torch.from_numpy(self.ep_length.copy()),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.venv.load_state_dict(_arrays(state["env"]))
        self.ep_return = state["ep_return"].numpy().copy()
        self.ep_length = state["ep_length"].numpy().copy()
        self._observe()


def _tensors(x: Any) -> Any:
    """numpy arrays -> tensors, recursively (checkpoints hold tensors and plain values only)."""
    if isinstance(x, np.ndarray):
        return torch.from_numpy(x.copy())
    if isinstance(x, dict):
        return {k: _tensors(v) for k, v in x.items()}
    return x


def _arrays(x: Any) -> Any:
    if isinstance(x, torch.Tensor):
        return x.numpy().copy()
    if isinstance(x, dict):
        return {k: _arrays(v) for k, v in x.items()}
    return x
