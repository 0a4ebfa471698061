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
- the charger's lead: how long it stays busy after the drone's clock, over a full charge's time;
- with ``lookahead``: where the drone's energy next runs short if it observes on from here, each
  PoI for tau_max: the first PoI p_j (j > i) at which GRD's test (observe p_j for tau_max and still
  reach its nearest charging point) fails, or the way home; as a one-hot over the charging points
  of that PoI's nearest one (the depot for the way home; all zero when nothing runs short), and
  the PoIs observed before that happens, over n. That point is where GRD next charges when its
  rule 2 applies, and so where GRD-ED sends the charger ahead: a learned policy otherwise has to
  predict the energy of several stages on to pre-position the charger
  (``experiments/clone_grd_ed.py`` measured how rarely a cloned actor gets that target right).

A learner option (``HaDMCConfig.decision_features``), not the paper's; parameter-free, batched in
torch, so actor and critic compute it inside their forward pass. A network also takes states
already turned into features (rows of width ``out_dim``) as they are: the training replay
(``hadmc.feature_replay``) computes each stored state's features once and serves those.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import torch
from torch import nn

from drone_charger_marl import constants as C
from drone_charger_marl.observation import CHARGER_SIZE, CP_SIZE, DRONE_SIZE, POI_SIZE, poi_count
from hadmc.canonical import permute_obs

_CACHE: list[tuple[tuple, torch.Tensor, torch.Tensor]] = []
"""The last two (key, input, output) of any DecisionFeatures (see ``forward``)."""

_STATES: OrderedDict[tuple, np.ndarray] = OrderedDict()
"""The last few single states' features (``of_state``): acting on a state, storing it as the last
transition's next state and storing it as the next transition's state compute them once."""
_STATES_KEPT = 4


def feature_size(m: int, lookahead: bool = False) -> int:
    return 4 * m + 5 + (m + 1 if lookahead else 0)


def _distances(points: torch.Tensor, at: torch.Tensor) -> torch.Tensor:
    """Euclidean distances from ``at`` (B, 2), or each of (B, k, 2), to each of ``points`` (B, m, 2):
    (B, m) or (B, k, m). cdist's direct mode gives linalg.norm's values bit for bit, several times
    faster than norm over a broadcast (B, k, m, 2) difference (it builds none)."""
    rows = at.unsqueeze(1) if at.dim() == 2 else at
    out = torch.cdist(rows, points, compute_mode="donot_use_mm_for_euclid_dist")
    return out.squeeze(1) if at.dim() == 2 else out


class DecisionFeatures(nn.Module):
    """obs (B, obs_dim) -> [obs, features] (B, obs_dim + feature_size(m, lookahead))."""

    def __init__(
        self,
        obs_dim: int,
        m: int,
        area_size: float,
        capacity: float,
        tau_scale: float,
        lookahead: bool = False,
        canonical: bool = False,
        canonical_key: str = "angle",
    ) -> None:
        super().__init__()
        self.n = poi_count(obs_dim, m)
        self.m, self.area, self.capacity, self.tau_scale = m, area_size, capacity, tau_scale
        self.lookahead = lookahead
        self.canonical = canonical
        """``canonical_order``: charging points in clockwise rank order (``hadmc.canonical``), in the
        observation passed on and in every per-point feature."""
        self.canonical_key = canonical_key
        """``canonical_key``: which rank order (``hadmc.config.CANONICAL_KEYS``)."""
        self.obs_dim = obs_dim
        self.out_dim = obs_dim + feature_size(m, lookahead)
        self.poi0 = DRONE_SIZE + CHARGER_SIZE
        self.cp0 = self.poi0 + POI_SIZE * self.n

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if obs.shape[-1] == self.out_dim:  # already features (``hadmc.feature_replay``'s batches)
            return obs
        if obs.shape[-1] != self.obs_dim:
            raise ValueError(
                f"obs has {obs.shape[-1]} columns; DecisionFeatures takes states ({self.obs_dim}) "
                f"or their features ({self.out_dim})."
            )
        # one TD3 update feeds the same two batches (obs, next_obs) to up to five networks, each with
        # its own copy of this module: compute each batch once (the cache holds the inputs, so their
        # ids stay unique; ``_version`` changes if a batch is written in place)
        key = (id(obs), obs._version, *self._settings())
        for entry_key, _, out in _CACHE:
            if entry_key == key:
                return out
        out = self._compute(obs)
        _CACHE.append((key, obs, out))
        del _CACHE[:-2]
        return out

    def _settings(self) -> tuple:
        """What the features depend on besides the state."""
        return (
            self.n,
            self.m,
            self.area,
            self.capacity,
            self.tau_scale,
            self.lookahead,
            self.canonical,
            self.canonical_key,
        )

    @torch.inference_mode()
    def of_states(self, obs: np.ndarray) -> np.ndarray:
        """States (B, obs_dim) as numpy -> their features (B, out_dim), computed now (no cache)."""
        return self._compute(torch.as_tensor(obs, dtype=torch.float32)).numpy()

    def of_state(self, obs: np.ndarray) -> np.ndarray:
        """One state (obs_dim,) -> its features (out_dim,), from the last few states' if there."""
        state = np.asarray(obs, dtype=np.float32)
        key = (state.tobytes(), *self._settings())
        out = _STATES.get(key)
        if out is None:
            out = _STATES[key] = self.of_states(state[None])[0]
            while len(_STATES) > _STATES_KEPT:
                _STATES.popitem(last=False)
        return out.copy()

    def _compute(self, obs: torch.Tensor) -> torch.Tensor:
        n, m, a, cap = self.n, self.m, self.area, self.capacity
        if self.canonical:
            anchor = self.charge_point(obs) if self.canonical_key == "grd" else None
            obs = permute_obs(obs, m, self.canonical_key, anchor)
        here, energy, done, flight, gamma_o, pois, cps = self._drone(obs)
        target = obs[:, 5:7] * a
        charger = obs[:, DRONE_SIZE : DRONE_SIZE + 2] * a
        full_charge = cap / (obs[:, DRONE_SIZE + 5] * C.GAMMA_C)
        charger_time = 1.0 / (obs[:, DRONE_SIZE + 4] * C.CHARGER_SPEED) / full_charge  # per distance
        rows = torch.arange(obs.shape[0], device=obs.device)
        has_next = done < n
        tau_max = torch.where(has_next, pois[rows, done.clamp(max=n - 1), 3] * self.tau_scale, 0.0)
        after = done + 1  # the target after p_{i+1}: p_{i+2}, or the depot
        after_xy = torch.where(
            (after < n).unsqueeze(1), pois[rows, after.clamp(max=n - 1), :2] * a, cps[:, 0]
        )
        after_xy = torch.where(has_next.unsqueeze(1), after_xy, target)
        to_cp = _distances(cps, here) * flight.unsqueeze(1) / cap
        cp_to_target = _distances(cps, target) * flight.unsqueeze(1) / cap
        charger_to_cp = _distances(cps, charger) * charger_time.unsqueeze(1)
        to_target = torch.linalg.norm(target - here, dim=-1) * flight / cap
        target_to_cp = cp_to_target.min(dim=1).values
        spare = energy / cap - to_target - gamma_o * tau_max / cap - target_to_cp
        onward = torch.linalg.norm(after_xy - target, dim=-1) * flight / cap
        lead = obs[:, DRONE_SIZE + 3] * C.TIME_SCALE_PER_POI * (n + 1) / full_charge
        parts = [
            to_cp,
            cp_to_target,
            charger_to_cp,
            energy.unsqueeze(1) / cap - to_cp,
            torch.stack([to_target, target_to_cp, spare, onward, lead], dim=1),
        ]
        if self.lookahead:
            parts.extend(self._shortfall(here, energy, done, flight, gamma_o, pois, cps))
        return torch.cat([obs, torch.cat(parts, dim=1).to(obs.dtype)], dim=1)

    @property
    def point_size(self) -> int:
        """How many of the features are each charging point's own: four, and the ``lookahead`` flag."""
        return 4 + int(self.lookahead)

    def per_point(self, features: torch.Tensor) -> torch.Tensor:
        """This module's output (B, out_dim) -> (B, m, ``point_size``): the per-point features (the
        four (B, m) blocks and the ``lookahead`` one-hot), point by point."""
        m, start = self.m, self.out_dim - feature_size(self.m, self.lookahead)
        blocks = features[:, start : start + 4 * m].reshape(-1, 4, m)
        if self.lookahead:
            flag = start + 4 * m + 5
            blocks = torch.cat([blocks, features[:, flag : flag + m].unsqueeze(1)], dim=1)
        return blocks.transpose(1, 2)

    def _drone(self, obs: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """(here, energy, PoIs done, flight energy per distance, gamma_o, PoI blocks, cp positions)."""
        n, m, a = self.n, self.m, self.area
        here, energy = obs[:, 0:2] * a, obs[:, 2] * self.capacity
        done = torch.round(obs[:, 4] * n).long()
        flight = obs[:, 8] * C.GAMMA_F / (obs[:, 7] * C.DRONE_SPEED)
        gamma_o = obs[:, 9] * C.GAMMA_O
        cps = obs[:, self.cp0 : self.cp0 + CP_SIZE * m].reshape(-1, m, CP_SIZE)[..., :2] * a
        pois = obs[:, self.poi0 : self.cp0].reshape(-1, n, POI_SIZE)
        return here, energy, done, flight, gamma_o, pois, cps

    def charge_point(self, obs: torch.Tensor) -> torch.Tensor:
        """(B, obs_dim) -> (B,) long: the charging point (in the observation's order) of the
        ``lookahead`` one-hot, where GRD next charges if the drone observes on; -1 where it would not."""
        point, charges, _ = self._next_charge(*self._drone(obs))
        return torch.where(charges, point, -1)

    def charge_point_now(self, obs: torch.Tensor) -> torch.Tensor:
        """(B, obs_dim) -> (B,) long: where GRD charges at this stage (rules 2 and 3, in the
        observation's order), -1 where GRD observes p_{i+1} or flies home now."""
        drone = self._drone(obs)
        point, charges, first = self._next_charge(*drone)
        return torch.where(charges & (first == drone[2]), point, -1)

    def _shortfall(self, *drone: torch.Tensor) -> list[torch.Tensor]:
        """The ``lookahead`` features: [one-hot (B, m) of the charging point, PoIs before (B, 1)]
        (``drone``: the quantities of ``_drone``)."""
        point, charges, first = self._next_charge(*drone)
        done, xy = drone[2], drone[5]
        onehot = torch.nn.functional.one_hot(point, self.m).to(xy.dtype) * charges.unsqueeze(1).to(xy.dtype)
        return [onehot, ((first - done).to(xy.dtype) / self.n).unsqueeze(1)]

    def _next_charge(
        self,
        here: torch.Tensor,
        energy: torch.Tensor,
        done: torch.Tensor,
        flight: torch.Tensor,
        gamma_o: torch.Tensor,
        pois: torch.Tensor,
        cps: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(point (B,), whether GRD charges there (B,), index of the first short PoI (B,); n: none).

        Observing on from here, each PoI for tau_max: at the first target whose test fails (GRD's
        rule 1: observe p_j and still reach its nearest charging point; for the depot, reach it),
        GRD charges at that target's nearest charging point if the drone can reach it from where it
        then is (rule 2), else at the nearest one it can reach (rule 3)."""
        n, a = self.n, self.area
        xy, tau_max = pois[..., :2] * a, pois[..., 3] * self.tau_scale  # (B, n, 2), (B, n)
        poi_cp = _distances(cps, xy)  # (B, n, m)
        nearest_dist, nearest = poi_cp.min(dim=2)  # ties to the lower index, as GRD's c*
        index = torch.arange(n, device=xy.device).unsqueeze(0)
        ahead = index >= done.unsqueeze(1)  # PoIs not yet observed
        previous = torch.cat([xy[:, :1], xy[:, :-1]], dim=1)
        previous = torch.where((index == done.unsqueeze(1)).unsqueeze(2), here.unsqueeze(1), previous)
        cost = torch.linalg.norm(xy - previous, dim=-1) * flight.unsqueeze(1) + gamma_o.unsqueeze(1) * tau_max
        cost = torch.where(ahead, cost, 0.0)
        left = energy.unsqueeze(1) - torch.cumsum(cost, dim=1)  # energy after observing p_j
        short = ahead & (left - nearest_dist * flight.unsqueeze(1) < 0.0)
        any_short = short.any(dim=1)
        rows = torch.arange(xy.shape[0], device=xy.device)
        first = torch.where(any_short, short.float().argmax(dim=1), torch.full_like(done, n))
        j = first.clamp(max=n - 1)
        # where the drone stands when the test fails, its energy then, and the point rule 2 wants
        at_home_leg = ~any_short
        observed_all = done >= n
        last = torch.where(observed_all.unsqueeze(1), here, xy[:, n - 1])
        stand = torch.where(at_home_leg.unsqueeze(1), last, previous[rows, j])
        spare = torch.where(
            at_home_leg, torch.where(observed_all, energy, left[:, n - 1]), left[rows, j] + cost[rows, j]
        )
        wanted = torch.where(at_home_leg, 0, nearest[rows, j])
        to_cps = _distances(cps, stand)  # (B, m)
        reachable = (to_cps * flight.unsqueeze(1) <= spare.unsqueeze(1)) & (to_cps > 1e-6)
        home_short = at_home_leg & (to_cps[:, 0] * flight > spare)
        rule2 = reachable[rows, wanted]
        rule3 = torch.where(reachable, to_cps, torch.inf).argmin(dim=1)
        point = torch.where(rule2, wanted, rule3)
        charges = (any_short | home_short) & reachable.any(dim=1)
        return point, charges, first
