"""The ``canonical_order`` option: the charging points relabelled clockwise around the depot.

A deployment lists its charging points in the order they were drawn, which says nothing about
where they are, so "charger to c_k" means a different place on every deployment and a fixed
embedding table cannot give nearby points nearby rows. Relabelled by their clockwise angle around
the depot from 12 o'clock (the order the PoIs are visited in), rank k means roughly the same
direction everywhere, and the ``circle`` table code (``hadmc.decoder.table_rows``) can put rank k
at that direction in z. The depot keeps rank 0. The ranks are read from the observation (the
charging points' positions, fixed over a deployment), so the policy still acts from it alone:
the networks see the observation with the charging-point blocks in rank order (``permute_obs``,
inside ``hadmc.features.DecisionFeatures``), the decoder picks a row in rank order, and
``env_rows`` maps it back to the env's joint action. Ties in angle keep the env's order.

``canonical_key`` "detour" ranks them instead, per state, by the drone's flight through each point:
from where it stands to c_k and on to its next target (p_{i+1}, or the depot once all are
observed), shortest first. Rank 0 is then the cheapest place to charge at this stage, wherever the
deployment put it: the point an agent that charges from here needs most often, but a different
place from one stage to the next, so rank k no longer names a direction. Ties keep the env's order.

``canonical_key`` "grd" is "detour" with one point moved to rank 0: the ``lookahead`` feature's
point (``hadmc.features.DecisionFeatures.charge_point``), where GRD next charges if the drone
observes on from here. That is where GRD-ED sends the charger ahead while the drone observes, and,
once GRD's test fails for p_{i+1} (when ``defer_charging`` first allows a charge), where GRD charges
now. Row "observe, rank 0" is then GRD-ED's joint action and "charge, rank 0" GRD's, in every
state: the choice the policy learns is where and when to differ from them. Where GRD would not
charge again, the order is "detour"'s.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from drone_charger_marl.errors import ConfigError
from drone_charger_marl.observation import CP_SIZE, charging_points_start
from hadmc.config import CANONICAL_KEYS


def _blocks(obs: torch.Tensor, m: int) -> tuple[int, torch.Tensor]:
    """Where the charging-point blocks start, and the blocks as (B, m, CP_SIZE)."""
    cp0 = charging_points_start(obs.shape[-1], m)
    return cp0, obs[:, cp0 : cp0 + CP_SIZE * m].reshape(-1, m, CP_SIZE)


def _ranks(obs: torch.Tensor, cps: torch.Tensor, key: str, anchor: torch.Tensor | None) -> torch.Tensor:
    if key in ("detour", "grd"):
        if key == "grd" and anchor is None:
            raise ConfigError("key 'grd' needs anchor (the lookahead charging point of each row); got None.")
        return _detour_ranks(obs, cps, anchor if key == "grd" else None)
    if key != "angle":
        raise ConfigError(f"key ({key!r}) must be one of {CANONICAL_KEYS}.")
    xy = cps[..., :2].double()
    d = xy - xy[:, :1]  # around the depot, which is charging point 0
    angle = torch.remainder(torch.atan2(d[..., 0], d[..., 1]), 2 * math.pi)  # clockwise from +y
    angle[:, 0] = -1.0  # the depot first
    return torch.sort(angle, dim=1, stable=True).indices


def _detour_ranks(obs: torch.Tensor, cps: torch.Tensor, anchor: torch.Tensor | None) -> torch.Tensor:
    """The drone's position and next target are the observation's entries 0:2 and 5:7, in the
    charging points' own units (x/A, y/A), so no deployment constant is needed to rank. ``anchor``
    (B,): a point to put first in each row (-1: none)."""
    xy = cps[..., :2].double()
    here, target = obs[:, 0:2].double().unsqueeze(1), obs[:, 5:7].double().unsqueeze(1)
    flight = torch.linalg.norm(xy - here, dim=-1) + torch.linalg.norm(xy - target, dim=-1)
    if anchor is not None:
        first = torch.nn.functional.one_hot(anchor.clamp(min=0), cps.shape[1]).bool() & (
            anchor >= 0
        ).unsqueeze(1)
        flight = torch.where(first, -1.0, flight)
    return torch.sort(flight, dim=1, stable=True).indices


def point_ranks(
    obs: torch.Tensor, m: int, key: str = "angle", anchor: torch.Tensor | None = None
) -> torch.Tensor:
    """(B, obs_dim) -> (B, m) long: entry k is the env index of the charging point of rank k
    (``anchor``: key "grd"'s first point per row, -1 for none)."""
    return _ranks(obs, _blocks(obs, m)[1], key, anchor)


def permute_obs(
    obs: torch.Tensor, m: int, key: str = "angle", anchor: torch.Tensor | None = None
) -> torch.Tensor:
    """The observation with its charging-point blocks in rank order (the rest unchanged)."""
    cp0, cps = _blocks(obs, m)
    ordered = torch.gather(cps, 1, _ranks(obs, cps, key, anchor).unsqueeze(-1).expand(-1, -1, CP_SIZE))
    return torch.cat([obs[:, :cp0], ordered.reshape(obs.shape[0], -1), obs[:, cp0 + CP_SIZE * m :]], dim=1)


def env_rows(obs: np.ndarray, m: int, key: str = "angle", anchor: int = -1) -> np.ndarray:
    """(2m,) int: the env's joint action of each row in rank order, m a + ranks[k] for row m a + k."""
    first = torch.tensor([anchor]) if key == "grd" else None
    ranks = point_ranks(torch.as_tensor(obs, dtype=torch.float32).reshape(1, -1), m, key, first)[0].numpy()
    return np.concatenate([ranks, m + ranks])
