"""The PPO core's networks and its action layout.

- ``ActionLayout``: how the actor's outputs become the env's joint action (SPEC 7): the number of
  categorical choices, the mask over them, which Beta a choice's time comes from, and the map to
  ``(a_dis, time)``.
- ``ObsNormalizer``: running mean and variance of the observations (SB3's ``RunningMeanStd``
  update of float64 moments from each batch's float32 moments), applied as ``clip((x - mean) / sqrt(var + 1e-8), -10, 10)``; its buffers are
  saved with the actor, so a policy normalises as its training did.
- ``Actor``: an MLP trunk (tanh) with a masked categorical head and, for the hybrid action, a Beta
  head (alpha, beta = 1 + softplus) per time parameter; ``Critic``: an MLP V(s).

Initialisation is CleanRL's (orthogonal, gain sqrt(2) on hidden layers, 0.01 on the policy's output
layers, 1 on the value's), drawn from an explicit generator.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch
from torch import nn
from torch.distributions import Beta

from baselines.common.time_map import TimeMap
from baselines.ppo.config import PPOConfig
from drone_charger_marl.params import PhysicalParams

MASKED = torch.finfo(torch.float32).min
"""The logit of a masked choice (finite, so that 0 * log p stays 0)."""
U_EPS = 1e-6
"""A Beta sample is kept in [U_EPS, 1 - U_EPS] (its log-density is finite there)."""


@dataclasses.dataclass(frozen=True)
class ActionLayout:
    """The categorical's choices and the time parameters of one scenario (m charging points)."""

    m: int
    hybrid: bool
    """True: choices are the 2m joint actions and the time comes from a Beta; False: choices are
    joint action x ``times`` (index = len(times) * a_dis + t, as ``DiscreteJointActions``)."""
    times: tuple[float, ...]
    time_map: TimeMap

    @classmethod
    def from_config(cls, cfg: PPOConfig, m: int, params: PhysicalParams) -> ActionLayout:
        return cls(
            m,
            cfg.actions == "hybrid",
            tuple(float(t) for t in cfg.times),
            TimeMap.from_params(m, params),
        )

    @property
    def num_choices(self) -> int:
        return 2 * self.m if self.hybrid else 2 * self.m * len(self.times)

    @property
    def num_time_params(self) -> int:
        """Hybrid: one Beta per action type (0 charge, 1 observe)."""
        return 2 if self.hybrid else 0

    def choice_mask(self, joint_mask: np.ndarray) -> np.ndarray:
        """(..., 2m) joint mask -> (..., num_choices) bool mask of the categorical."""
        joint_mask = np.asarray(joint_mask, dtype=bool)
        return joint_mask if self.hybrid else np.repeat(joint_mask, len(self.times), axis=-1)

    def time_param(self, k: torch.Tensor) -> torch.Tensor:
        """Which Beta the time of choice ``k`` comes from."""
        return (k >= self.m).long()

    def to_env(self, k: np.ndarray, u: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Choices (B,) and Beta samples in (0, 1) (B,) -> (a_dis (B,) int64, time (B, 1) float64)."""
        k = np.asarray(k, dtype=np.int64)
        if self.hybrid:
            return k, self.time_map.to_times(k, 2.0 * np.asarray(u, dtype=np.float64) - 1.0)[:, None]
        a_dis, t = np.divmod(k, len(self.times))
        return a_dis, np.asarray(self.times, dtype=np.float64)[t][:, None]


class ObsNormalizer(nn.Module):
    """Running observation mean/variance (float64 buffers); ``forward`` normalises and clips."""

    def __init__(self, obs_dim: int, clip: float = 10.0, eps: float = 1e-8) -> None:
        super().__init__()
        self.clip, self.eps = clip, eps
        self.register_buffer("mean", torch.zeros(obs_dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(obs_dim, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(1e-4, dtype=torch.float64))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Fold a batch (N, obs_dim) into the running moments (Chan et al.'s parallel update)."""
        n = x.shape[0]
        batch_var, batch_mean = torch.var_mean(x.float(), 0, correction=0)  # one float32 pass
        batch_var, batch_mean = batch_var.double(), batch_mean.double()
        total = self.count + n
        delta = batch_mean - self.mean
        self.mean += delta * (n / total)
        self.var.copy_(
            (self.var * self.count + batch_var * n + delta.square() * self.count * n / total) / total
        )
        self.count.copy_(total)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        scale = (self.var + self.eps).rsqrt().float()
        return ((x.float() - self.mean.float()) * scale).clamp_(-self.clip, self.clip)


def _mlp(in_dim: int, hidden: tuple[int, ...]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(in_dim, width), nn.Tanh()]
        in_dim = width
    return nn.Sequential(*layers)


def _init(module: nn.Module, gain: float, generator: torch.Generator) -> None:
    for layer in module.modules():
        if isinstance(layer, nn.Linear):
            nn.init.orthogonal_(layer.weight, gain, generator=generator)
            nn.init.zeros_(layer.bias)


class Actor(nn.Module):
    """obs (normalised) -> masked logits over the choices, and Beta (alpha, beta) per time parameter."""

    def __init__(
        self, obs_dim: int, layout: ActionLayout, hidden: tuple[int, ...], generator: torch.Generator
    ) -> None:
        super().__init__()
        self.num_time_params = layout.num_time_params
        self.trunk = _mlp(obs_dim, hidden)
        self.logits = nn.Linear(hidden[-1], layout.num_choices)
        self.time = nn.Linear(hidden[-1], 2 * self.num_time_params) if self.num_time_params else None
        _init(self.trunk, math.sqrt(2), generator)
        _init(self.logits, 0.01, generator)
        if self.time is not None:
            _init(self.time, 0.01, generator)

    def forward(
        self, obs: torch.Tensor, mask: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
        """(logits (N, K) with masked choices at ``MASKED``, alpha (N, P), beta (N, P)); a row whose
        mask allows nothing is left unmasked."""
        h = self.trunk(obs)
        logits = self.logits(h)
        if mask is not None:
            logits = logits.masked_fill(~(mask | ~mask.any(-1, keepdim=True)), MASKED)
        if self.time is None:
            return logits, None, None
        ab = 1.0 + nn.functional.softplus(self.time(h))
        return logits, ab[:, : self.num_time_params], ab[:, self.num_time_params :]


class Critic(nn.Module):
    """V(s) of the normalised observation."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...], generator: torch.Generator) -> None:
        super().__init__()
        self.trunk = _mlp(obs_dim, hidden)
        self.out = nn.Linear(hidden[-1], 1)
        _init(self.trunk, math.sqrt(2), generator)
        _init(self.out, 1.0, generator)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.out(self.trunk(obs)).squeeze(-1)


def beta(alpha: torch.Tensor, beta_: torch.Tensor) -> Beta:
    """The Beta distribution (no argument validation: the parameters are > 1 by construction)."""
    return Beta(alpha, beta_, validate_args=False)
