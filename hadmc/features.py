"""Decision features: the travel energies and times a stage's choice depends on, read from the observation.

The observation (``drone_charger_marl.observation``) gives positions, not distances, and lists all
n PoIs at fixed places, so a network has to learn Euclidean geometry and to find the next PoI
among n blocks before it can tell a short detour from a long one; at 30-40 PoIs most of the
vector is irrelevant to the stage at hand. These features put the quantities GRD's and the
shield's rules use next to the raw observation (which is kept, so nothing is lost):

- per charging point k (depot first): the drone's flight energy to c_k, the flight energy from c_k
  to the next target, both over the capacity, and the charger's travel time from where it is (or is
  heading) to c_k over a full charge's time (capacity / gamma_c);
- for the next target p_{i+1} (the depot once all are observed): the flight energy to it, the least
  flight energy from it to a charging point, the energy left after flying there, observing it for
  tau_max and flying to its nearest charging point (GRD's test; < 0: observing fully now cannot be
  survived without a charge first), and the flight energy from it to the target after it;
- the charger's lead: how long it stays busy after the drone's clock, over a full charge's time.

A learner option (``HaDMCConfig.decision_features``), not the paper's; parameter-free, batched in
torch, so actor and critic compute it inside their forward pass and the replay buffer keeps raw
observations.
"""

from __future__ import annotations

import torch
from torch import nn

from drone_charger_marl import constants as C
from drone_charger_marl.observation import CHARGER_SIZE, CP_SIZE, DRONE_SIZE, POI_SIZE, poi_count

_CACHE: list[tuple[tuple, torch.Tensor, torch.Tensor]] = []
"""The last two (key, input, output) of any DecisionFeatures (see ``forward``)."""


def feature_size(m: int) -> int:
    return 4 * m + 5


class DecisionFeatures(nn.Module):
    """obs (B, obs_dim) -> [obs, features] (B, obs_dim + 4 m + 5)."""

    def __init__(self, obs_dim: int, m: int, area_size: float, capacity: float, tau_scale: float) -> None:
        super().__init__()
        self.n = poi_count(obs_dim, m)
        self.m, self.area, self.capacity, self.tau_scale = m, area_size, capacity, tau_scale
        self.out_dim = obs_dim + feature_size(m)
        self.poi0 = DRONE_SIZE + CHARGER_SIZE
        self.cp0 = self.poi0 + POI_SIZE * self.n

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        # one TD3 update feeds the same two batches (obs, next_obs) to up to five networks, each with
        # its own copy of this module: compute each batch once (the cache holds the inputs, so their
        # ids stay unique; ``_version`` changes if a batch is written in place)
        key = (id(obs), obs._version, self.n, self.m, self.area, self.capacity, self.tau_scale)
        for entry_key, _, out in _CACHE:
            if entry_key == key:
                return out
        out = self._compute(obs)
        _CACHE.append((key, obs, out))
        del _CACHE[:-2]
        return out

    def _compute(self, obs: torch.Tensor) -> torch.Tensor:
        n, m, a, cap = self.n, self.m, self.area, self.capacity
        here, target = obs[:, 0:2] * a, obs[:, 5:7] * a
        energy = obs[:, 2] * cap
        done = torch.round(obs[:, 4] * n).long()
        flight = obs[:, 8] * C.GAMMA_F / (obs[:, 7] * C.DRONE_SPEED)  # energy per distance
        gamma_o = obs[:, 9] * C.GAMMA_O
        charger = obs[:, DRONE_SIZE : DRONE_SIZE + 2] * a
        full_charge = cap / (obs[:, DRONE_SIZE + 5] * C.GAMMA_C)
        charger_time = 1.0 / (obs[:, DRONE_SIZE + 4] * C.CHARGER_SPEED) / full_charge  # per distance
        cps = obs[:, self.cp0 : self.cp0 + CP_SIZE * m].reshape(-1, m, CP_SIZE)[..., :2] * a
        pois = obs[:, self.poi0 : self.cp0].reshape(-1, n, POI_SIZE)
        rows = torch.arange(obs.shape[0], device=obs.device)
        has_next = done < n
        tau_max = torch.where(has_next, pois[rows, done.clamp(max=n - 1), 3] * self.tau_scale, 0.0)
        after = done + 1  # the target after p_{i+1}: p_{i+2}, or the depot
        after_xy = torch.where(
            (after < n).unsqueeze(1), pois[rows, after.clamp(max=n - 1), :2] * a, cps[:, 0]
        )
        after_xy = torch.where(has_next.unsqueeze(1), after_xy, target)
        to_cp = torch.linalg.norm(cps - here.unsqueeze(1), dim=-1) * flight.unsqueeze(1) / cap
        cp_to_target = torch.linalg.norm(cps - target.unsqueeze(1), dim=-1) * flight.unsqueeze(1) / cap
        charger_to_cp = torch.linalg.norm(cps - charger.unsqueeze(1), dim=-1) * charger_time.unsqueeze(1)
        to_target = torch.linalg.norm(target - here, dim=-1) * flight / cap
        target_to_cp = cp_to_target.min(dim=1).values
        spare = energy / cap - to_target - gamma_o * tau_max / cap - target_to_cp
        onward = torch.linalg.norm(after_xy - target, dim=-1) * flight / cap
        lead = obs[:, DRONE_SIZE + 3] * C.TIME_SCALE_PER_POI * (n + 1) / full_charge
        features = torch.cat(
            [
                to_cp,
                cp_to_target,
                charger_to_cp,
                energy.unsqueeze(1) / cap - to_cp,
                torch.stack([to_target, target_to_cp, spare, onward, lead], dim=1),
            ],
            dim=1,
        )
        return torch.cat([obs, features.to(obs.dtype)], dim=1)
