"""Native vector environments: SPEC 3-5 stepped for B deployments at once in numpy arrays.

Collecting millions of stages through one Python ``Simulator`` per environment costs tens
of microseconds a stage; here every rule of ``drone_charger_marl.simulator`` is written as
array operations over the batch (no Python loop over environments in ``step``), so a
stage of 4096 environments costs about as much as a few stages of one.

Two front ends share one batched core:

* ``JointVectorEnv``: a ``gymnasium.vector.VectorEnv``, the ``vector_entry_point`` of
  ``drone_charger_marl/Joint-v1`` (SPEC 7). ``gymnasium.make_vec(JOINT_ID, num_envs=B,
  vectorization_mode="vector_entry_point", scenario=...)`` returns it, and with the same
  seeds and actions it yields exactly what ``vectorization_mode="sync"`` yields (sub-env
  ``i`` seeded with ``seed + i``; NEXT_STEP autoreset, declared in
  ``metadata["autoreset_mode"]``): observations, rewards, terminations, truncations,
  ``info["action_mask"]``, ``info["metrics"]`` and ``info["case"]``.
* ``JointDiscreteVectorEnv`` / ``JointBoxVectorEnv``: the vector entry points of
  ``JointDiscrete-v1`` / ``JointBox-v1``, thin adapters over ``JointVectorEnv`` that map the
  (B,) indices / (B, 2) boxes to joint actions in arrays (the same maps as the single-env
  wrappers) and match ``vectorization_mode="sync"`` the same way.
* ``ParallelVectorEnv``: the two-agent view for multi-agent learners, dicts keyed by
  ``drone_0`` / ``charger_0`` holding batched arrays, same autoreset.

One documented difference from the sync env: ``info["applied_action"][agent]`` is a float
(B, 2) array ``[discrete, applied time]`` instead of an object array of tuples (building B
tuples a step would need a Python loop); ``a, t = info["applied_action"]["drone_0"][i]``
works on both.

Deployments are drawn at each (auto)reset exactly as ``DroneChargerParallelEnv._select``
draws them: environment ``i`` owns a ``gymnasium.utils.seeding.np_random`` generator and
takes ``integers(len(deployments))`` from it per reset. The draws are taken in blocks
(``integers(k, size=block)`` yields the same numbers as ``block`` single calls), so the
stream is the single env's while ``step`` stays loop-free.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from drone_charger_marl import constants as C
from drone_charger_marl.deployment import Deployment, check_feasible
from drone_charger_marl.env import AGENTS, CHARGER, DRONE, check_seed, resolve_deployments, resolve_reward
from drone_charger_marl.errors import ConfigError, InvalidActionError, InvalidActionTypeError
from drone_charger_marl.joint import box_ranges, box_to_hybrid, check_times, discrete_mask, discrete_to_hybrid
from drone_charger_marl.observation import (
    CHARGER_SIZE,
    CP_SIZE,
    DRONE_SIZE,
    POI_SIZE,
    RELATIVE_CP_SIZE,
    RELATIVE_SIZE,
    check_observation,
    observation_size,
    observation_space,
    spec_size,
)
from drone_charger_marl.reward import ARRIVAL_ENERGY_FLOOR, RewardConfig, check_rate
from drone_charger_marl.simulator import travel_tables
from drone_charger_marl.spaces import _short, as_array, charger_action_space, drone_action_space, hybrid_space
from drone_charger_marl.standard_set import get_deployment

CASE_OBS, CASE_CHG, CASE_END, CASE_FAIL = 0, 1, 2, 3
CASE_NAMES = np.array(["obs", "chg", "end", "fail"], dtype=object)
"""``info["case"]`` strings by case code (as ``StageResult.case``)."""
FAILURE_NONE, FAILURE_DEPLETION, FAILURE_STRANDED = 0, 1, 2
FAILURE_NAMES = np.array([None, "depletion", "stranded"], dtype=object)
"""``metrics["failure"]`` values by failure code."""
DEFAULT_DRAW_BLOCK = 64
MAX_NUM_ENVS = 2**20
"""The most environments one vector env holds (its state arrays are allocated up front)."""


def _check_num_envs(num_envs: Any) -> int:
    if (
        isinstance(num_envs, (bool, np.bool_))
        or not isinstance(num_envs, (int, np.integer))
        or not 1 <= num_envs <= MAX_NUM_ENVS
    ):
        raise ConfigError(f"num_envs ({_short(num_envs)}) must be an integer in [1, {MAX_NUM_ENVS}].")
    return int(num_envs)


class DeploymentSampler:
    """Per-environment deployment draws that replay each single env's RNG stream.

    Environment ``i`` has the generator ``seeding.np_random(seed_i)`` that its
    ``DroneChargerParallelEnv`` would have, and its k-th reset uses the k-th value of
    ``integers(num_deployments)``. Values are drawn ``block`` at a time, so a draw in
    ``step`` is an array lookup; only the rare refill loops (over the exhausted envs).
    """

    def __init__(self, num_envs: int, num_deployments: int, block: int = DEFAULT_DRAW_BLOCK) -> None:
        self.num_envs = _check_num_envs(num_envs)
        if num_deployments < 1:
            raise ConfigError(f"num_deployments ({num_deployments!r}) must be >= 1.")
        if isinstance(block, bool) or not isinstance(block, int) or block < 1:
            raise ConfigError(f"block ({block!r}) must be a positive integer.")
        self.num_deployments = num_deployments
        self.block = block
        self.generators: list[np.random.Generator | None] = [None] * self.num_envs
        self.pool = np.zeros((self.num_envs, block), dtype=np.int64)
        self.next = np.full(self.num_envs, block, dtype=np.int64)

    def seed(self, env_ids: np.ndarray, seeds: Sequence[int | None]) -> None:
        """Reseed the given envs (a ``None`` seed keeps the env's current stream)."""
        for i, s in zip(env_ids.tolist(), seeds, strict=True):
            if s is not None:
                self.generators[i] = seeding.np_random(s)[0]
                self.next[i] = self.block  # discard pre-drawn values of the old stream

    def draw(self, env_ids: np.ndarray) -> np.ndarray:
        """The next deployment index of each env in ``env_ids`` (distinct ids)."""
        if self.num_deployments == 1:  # the single env draws nothing then
            return np.zeros(env_ids.size, dtype=np.int64)
        exhausted = env_ids[self.next[env_ids] >= self.block]
        for i in exhausted.tolist():
            gen = self.generators[i]
            if gen is None:  # never seeded: fresh entropy, as an unseeded single env
                gen = self.generators[i] = seeding.np_random(None)[0]
            self.pool[i] = gen.integers(self.num_deployments, size=self.block)
            self.next[i] = 0
        out = self.pool[env_ids, self.next[env_ids]]
        self.next[env_ids] += 1
        return out

    def state_dict(self, env_ids: Sequence[int] | None = None) -> dict[str, Any]:
        """The draw state (generators, pre-drawn values, positions) as plain values, for checkpoints;
        of the envs ``env_ids`` only (in that order) when given, for a sampler of that many envs."""
        ids = list(range(self.num_envs)) if env_ids is None else [int(i) for i in env_ids]
        return {
            "generators": [
                None if self.generators[i] is None else json.dumps(self.generators[i].bit_generator.state)
                for i in ids
            ],
            "pool": self.pool[ids].tolist(),
            "next": self.next[ids].tolist(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore ``state_dict()``'s state (same num_envs and block)."""
        pool = np.asarray(state["pool"], dtype=np.int64)
        if pool.shape != self.pool.shape or len(state["generators"]) != self.num_envs:
            raise ConfigError(
                f"sampler state of shape {pool.shape} does not fit this sampler ({self.pool.shape})."
            )
        for i, g in enumerate(state["generators"]):
            if g is None:
                self.generators[i] = None
            else:
                gen = seeding.np_random(0)[0]
                gen.bit_generator.state = json.loads(g)
                self.generators[i] = gen
        self.pool[:] = pool
        self.next[:] = np.asarray(state["next"], dtype=np.int64)


class BatchedSimulator:
    """The state of B episodes and their stage transition, as arrays (SPEC 3-5).

    A line-by-line array transcription of ``Simulator.step`` (same operations in the same
    order, so float results are bit-identical). Per-deployment tables (travel times, PoI
    times, static observation entries) are stacked over the deployment list and gathered
    by each env's deployment index. Nodes: 0..m-1 charging points, m..m+n-1 PoIs.
    """

    def __init__(
        self,
        deployments: Sequence[Deployment],
        num_envs: int,
        reward: RewardConfig | None = None,
        observation: str = "spec",
    ) -> None:
        self.deployments = list(deployments)
        self.num_envs = b = _check_num_envs(num_envs)
        self.reward_cfg = reward if reward is not None else RewardConfig()
        self.rate = self.reward_cfg.rate
        """rho of the rate reward (utility per time unit), shared by every env."""
        self.observation = check_observation(observation)
        first = self.deployments[0]
        self.n, self.m = n, m = first.n, first.m
        self.num_nodes = n + m
        self.max_stages = C.TRUNCATION_FACTOR * (n + 1)
        self.obs_size = observation_size(n, m, self.observation)
        self.rel0 = spec_size(n, m) if self.observation == "relative" else None
        """Where the ``"relative"`` block starts (None in the ``"spec"`` mode)."""
        self.poi0 = DRONE_SIZE + CHARGER_SIZE
        self.cp0 = self.poi0 + POI_SIZE * n
        # ``simulator.travel_tables`` builds the reference simulator's tables too: the same floats.
        tables = [travel_tables(d) for d in self.deployments]
        self.t_drone = np.stack([t[1] for t in tables]).reshape(-1)
        """(D * N * N,) t(x, y) at [d * N * N + x * N + y]."""
        self.t_drone_cp = np.stack([t[1][:, :m] for t in tables]).reshape(-1, m)
        """(D * N, m) t(x, c_k) at row d * N + x."""
        self.t_charger = np.stack([t[2] for t in tables]).reshape(-1)
        """(D * m * m,) t~(c_j, c_k) at [d * m * m + j * m + k]."""
        self.tau_min = np.stack([d.tau_min for d in self.deployments]).reshape(-1)
        self.tau_max = np.stack([d.tau_max for d in self.deployments]).reshape(-1)
        self.zeta = np.stack([d.zeta for d in self.deployments]).reshape(-1)
        params = [d.params for d in self.deployments]
        self._dep_capacity = np.array([p.capacity for p in params])
        self._dep_gamma_f = np.array([p.gamma_f for p in params])
        self._dep_gamma_o = np.array([p.gamma_o for p in params])
        self._dep_gamma_c = np.array([p.gamma_c for p in params])
        self._dep_tau_scale = np.array([max(p.tau_max_choices) for p in params])
        self._dep_charge_scale = np.array([p.max_charge_time for p in params])
        areas = np.array([p.area_size for p in params])
        xy = np.stack([t[0] for t in tables]) / areas[:, None, None]
        del tables
        self.node_x = xy[:, :, 0].reshape(-1)
        self.node_y = xy[:, :, 1].reshape(-1)
        self.time_scale = C.TIME_SCALE_PER_POI * (n + 1)
        self.base_obs = self._static_observations()
        self.deployment_ids = np.array([d.id for d in self.deployments], dtype=object)
        # Per-env state (the fields of Simulator.reset) and per-env copies of parameters.
        self.dep = np.zeros(b, dtype=np.int64)
        self.done = np.zeros(b, dtype=np.int64)
        self.pos = np.zeros(b, dtype=np.int64)
        self.cp = np.zeros(b, dtype=np.int64)
        self.stage = np.zeros(b, dtype=np.int64)
        self.charging_stops = np.zeros(b, dtype=np.int64)
        self.energy = np.zeros(b)
        self.t_d = np.zeros(b)
        self.t_c = np.zeros(b)
        self.utility = np.zeros(b)
        self.sum_nu = np.zeros(b)
        self.flight_time = np.zeros(b)
        self.observing_time = np.zeros(b)
        self.charging_time = np.zeros(b)
        self.waiting_time = np.zeros(b)
        self.paid = np.zeros(b)
        self.success = np.zeros(b, dtype=bool)
        self.failed = np.zeros(b, dtype=bool)
        self.truncated = np.zeros(b, dtype=bool)
        self.failure = np.zeros(b, dtype=np.int8)
        self.tau_assigned = np.zeros((b, n))
        self.cp_charge = np.zeros((b, m))
        self.capacity = np.zeros(b)
        self.gamma_f = np.zeros(b)
        self.gamma_o = np.zeros(b)
        self.gamma_c = np.zeros(b)
        self.tau_scale = np.ones(b)
        self.charge_scale = np.ones(b)
        self.obs = np.zeros((b, self.obs_size), dtype=np.float32)
        self.reach = np.zeros((b, m), dtype=bool)
        self.can_observe = np.zeros(b, dtype=bool)
        self._rows = np.arange(b)
        self.reset(self._rows, np.zeros(b, dtype=np.int64))

    STATE_FIELDS = (
        "dep", "done", "pos", "cp", "stage", "charging_stops", "energy", "t_d", "t_c", "utility",
        "sum_nu", "flight_time", "observing_time", "charging_time", "waiting_time", "success",
        "failed", "truncated", "failure", "tau_assigned", "cp_charge", "capacity", "gamma_f",
        "gamma_o", "gamma_c", "tau_scale", "charge_scale", "obs", "reach", "can_observe", "paid",
    )  # fmt: skip
    """The per-env arrays (first axis B) that are the whole state of the B episodes."""
    OPTIONAL_STATE = ("paid",)
    """Fields added after the first checkpoints: a state without one loads it as zeros."""

    def state_dict(self, env_ids: np.ndarray) -> dict[str, np.ndarray]:
        """Copies of the state arrays' rows ``env_ids`` (``STATE_FIELDS``)."""
        return {name: getattr(self, name)[env_ids].copy() for name in self.STATE_FIELDS}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Put ``state_dict``'s rows (B of them, same shapes and dtypes) back."""
        for name in self.STATE_FIELDS:
            current = getattr(self, name)
            if name in self.OPTIONAL_STATE and name not in state:
                setattr(self, name, np.zeros_like(current))
                continue
            value = np.asarray(state[name])
            if value.shape != current.shape or value.dtype != current.dtype:
                raise ConfigError(
                    f"env state {name!r} is {value.dtype}{value.shape}; this env needs {current.dtype}{current.shape}."
                )
            setattr(self, name, value.copy())

    def set_rate(self, rate: float) -> None:
        """Set rho of the rate reward for every env (a finite number >= 0), from the next stage on."""
        self.rate = check_rate(rate)

    def _static_observations(self) -> np.ndarray:
        """(D, obs_size) float32: what ``ObservationEncoder.base`` holds per deployment."""
        base = np.zeros((len(self.deployments), self.obs_size), dtype=np.float32)
        n, m = self.n, self.m
        for k, d in enumerate(self.deployments):
            p = d.params
            row = base[k]
            row[7:10] = (p.drone_speed / C.DRONE_SPEED, p.gamma_f / C.GAMMA_F, p.gamma_o / C.GAMMA_O)
            row[DRONE_SIZE + 4 : DRONE_SIZE + 6] = (p.charger_speed / C.CHARGER_SPEED, p.gamma_c / C.GAMMA_C)
            pois = row[self.poi0 : self.cp0].reshape(n, POI_SIZE)
            tau_scale = max(p.tau_max_choices)
            pois[:, :2] = d.poi_xy / p.area_size
            pois[:, 2] = d.tau_min / tau_scale
            pois[:, 3] = d.tau_max / tau_scale
            row[self.cp0 : self.cp0 + CP_SIZE * m].reshape(m, CP_SIZE)[:, :2] = d.cp_xy / p.area_size
        return base

    # ----------------------------------------------------------------------------- reset
    def reset(self, env_ids: np.ndarray, dep_ids: np.ndarray) -> None:
        """Start a fresh episode on deployment ``dep_ids[k]`` in env ``env_ids[k]``."""
        if env_ids.size == 0:
            return
        self.dep[env_ids] = dep_ids
        for name in ("done", "pos", "cp", "stage", "charging_stops"):
            getattr(self, name)[env_ids] = 0
        for name in (
            "t_d",
            "t_c",
            "utility",
            "sum_nu",
            "flight_time",
            "observing_time",
            "charging_time",
            "waiting_time",
            "paid",
        ):
            getattr(self, name)[env_ids] = 0.0
        for name in ("success", "failed", "truncated"):
            getattr(self, name)[env_ids] = False
        self.failure[env_ids] = FAILURE_NONE
        self.tau_assigned[env_ids] = 0.0
        self.cp_charge[env_ids] = 0.0
        self.capacity[env_ids] = self._dep_capacity[dep_ids]
        self.energy[env_ids] = self._dep_capacity[dep_ids]
        self.gamma_f[env_ids] = self._dep_gamma_f[dep_ids]
        self.gamma_o[env_ids] = self._dep_gamma_o[dep_ids]
        self.gamma_c[env_ids] = self._dep_gamma_c[dep_ids]
        self.tau_scale[env_ids] = self._dep_tau_scale[dep_ids]
        self.charge_scale[env_ids] = self._dep_charge_scale[dep_ids]
        self.obs[env_ids] = self.base_obs[dep_ids]

    # ----------------------------------------------------------------------------- masks
    def refresh(self) -> None:
        """Recompute masks and the dynamic observation entries from the state."""
        n, m, nn = self.n, self.m, self.num_nodes
        dep, pos, done = self.dep, self.pos, self.done
        node = dep * nn
        limit = self.energy + C.ENERGY_EPS
        self.reach = self.gamma_f[:, None] * self.t_drone_cp[node + pos] <= limit[:, None]
        pending = done < n
        nxt = np.where(pending, m + done, 0)
        flight = self.t_drone[node * nn + pos * nn + nxt]
        need = self.gamma_f * flight
        tau_lo = self.tau_min[dep * n + np.minimum(done, n - 1)]
        need = np.where(pending, need + self.gamma_o * tau_lo, need)
        self.can_observe = need <= limit
        ts = self.time_scale
        obs = self.obs
        obs[:, 0] = self.node_x[node + pos]
        obs[:, 1] = self.node_y[node + pos]
        obs[:, 2] = self.energy / self.capacity
        obs[:, 3] = self.t_d / ts
        obs[:, 4] = done / n
        obs[:, 5] = self.node_x[node + nxt]
        obs[:, 6] = self.node_y[node + nxt]
        obs[:, DRONE_SIZE] = self.node_x[node + self.cp]
        obs[:, DRONE_SIZE + 1] = self.node_y[node + self.cp]
        obs[:, DRONE_SIZE + 2] = self.t_c / ts
        lead = self.t_c - self.t_d
        obs[:, DRONE_SIZE + 3] = np.where(lead > 0.0, lead, 0.0) / ts
        if self.rel0 is not None:  # observation.ObservationEncoder._relative, in arrays
            r, cap = self.rel0, self.capacity
            air = cap / self.gamma_f
            obs[:, r] = flight / air
            obs[:, r + 1] = (self.energy - need) / cap
            obs[:, r + 2] = (self.max_stages - self.stage) / self.max_stages
            to_cp = self.t_drone_cp[node + pos]
            first = r + RELATIVE_SIZE
            step = RELATIVE_CP_SIZE
            obs[:, first::step] = to_cp / air[:, None]
            obs[:, first + 1 :: step] = (self.energy[:, None] - self.gamma_f[:, None] * to_cp) / cap[:, None]
            obs[:, first + 2 :: step] = self.t_charger.reshape(-1, m)[dep * m + self.cp] / air[:, None]

    def drone_mask(self) -> np.ndarray:
        """(B, 2) int8 [charge allowed, observe allowed]."""
        return np.stack([self.reach.any(axis=1), self.can_observe], axis=1).astype(np.int8)

    def joint_mask(self) -> np.ndarray:
        """(B, 2m) int8 over joint actions m * a + c_k (as ``joint.joint_mask``)."""
        mask = np.empty((self.num_envs, 2 * self.m), dtype=np.int8)
        mask[:, : self.m] = self.reach
        mask[:, self.m :] = self.can_observe[:, None]
        return mask

    # ----------------------------------------------------------------------------- step
    def step(
        self,
        a: np.ndarray,
        tau: np.ndarray,
        ck: np.ndarray,
        tau_c: np.ndarray,
        active: np.ndarray,
        reset_ids: np.ndarray | None = None,
        reset_deps: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """Execute one stage in every env where ``active``; others keep their state.

        ``a`` in {0, 1}, ``ck`` in [0, m) (int64), ``tau``/``tau_c`` finite float64. Envs in
        ``reset_ids`` (inactive ones) start a new episode on ``reset_deps`` in the same pass,
        so masks and observations are refreshed once. Returns arrays ``reward``, ``case``,
        ``tau``/``charge_time`` (applied), ``terminated``, ``truncated`` (meaningful where
        ``active``).
        """
        n, m, nn = self.n, self.m, self.num_nodes
        cfg = self.reward_cfg
        dep, x, e_x, start, j = self.dep, self.pos, self.energy, self.t_d, self.cp
        gf, go, gc, cap = self.gamma_f, self.gamma_o, self.gamma_c, self.capacity
        row = dep * (nn * nn)
        pending = self.done < n
        observe = active & (a == 1) & pending
        finish = active & (a == 1) & ~pending
        charge = active & (a == 0)
        i = np.minimum(self.done, n - 1)
        poi = dep * n + i
        target = np.where(observe, m + i, np.where(finish, 0, ck))
        fl = self.t_drone[row + x * nn + target]
        lo, hi = self.tau_min[poi], self.tau_max[poi]
        tau_cl = np.where(tau < lo, lo, np.where(tau > hi, hi, tau))
        need = np.where(observe, gf * fl + go * tau_cl, gf * fl)
        depleted = active & (need > e_x + C.ENERGY_EPS)
        obs_ok = observe & ~depleted
        end_ok = finish & ~depleted
        chg_ok = charge & ~depleted
        moved = obs_ok | chg_ok
        e_k = np.where(e_x > need, e_x - need, 0.0)
        arrive_d = start + fl
        ct = self.t_charger[dep * (m * m) + j * m + ck]
        arrive_c = np.where(self.t_c > start, self.t_c, start) + ct
        meet = np.where(arrive_d > arrive_c, arrive_d, arrive_c)
        hi_c = (cap - e_k) / gc
        tc_cl = np.where(tau_c < 0.0, 0.0, np.where(tau_c > hi_c, hi_c, tau_c))
        t_after_chg = meet + tc_cl
        nu = np.where(tau_cl < lo, 0.0, np.minimum(tau_cl / hi, 1.0))
        # ---- state update
        self.stage = np.where(active, self.stage + 1, self.stage)
        self.energy = np.where(obs_ok | end_ok, e_k, np.where(chg_ok, np.minimum(e_k + gc * tc_cl, cap), e_x))
        self.t_d = np.where(
            obs_ok, arrive_d + tau_cl, np.where(end_ok, arrive_d, np.where(chg_ok, t_after_chg, start))
        )
        self.t_c = np.where(obs_ok, arrive_c, np.where(chg_ok, t_after_chg, self.t_c))
        self.cp = np.where(moved, ck, j)
        self.pos = np.where(obs_ok, m + i, np.where(end_ok, 0, np.where(chg_ok, ck, x)))
        ok = obs_ok | end_ok | chg_ok
        self.flight_time = np.where(ok, self.flight_time + fl, self.flight_time)
        self.observing_time = np.where(obs_ok, self.observing_time + tau_cl, self.observing_time)
        self.sum_nu = np.where(obs_ok, self.sum_nu + nu, self.sum_nu)
        self.utility = np.where(obs_ok, self.utility + self.zeta[poi] * nu, self.utility)
        self.waiting_time = np.where(chg_ok, self.waiting_time + (meet - arrive_d), self.waiting_time)
        self.charging_time = np.where(chg_ok, self.charging_time + tc_cl, self.charging_time)
        self.charging_stops = self.charging_stops + chg_ok
        self.done = self.done + obs_ok
        self.success = self.success | end_ok
        rows_obs = np.flatnonzero(obs_ok)
        self.tau_assigned[rows_obs, i[rows_obs]] = tau_cl[rows_obs]
        self.obs[rows_obs, self.poi0 + POI_SIZE * i[rows_obs] + 4] = (
            tau_cl[rows_obs] / self.tau_scale[rows_obs]
        )
        rows_chg = np.flatnonzero(chg_ok)
        ck_chg = ck[rows_chg]
        self.cp_charge[rows_chg, ck_chg] += tc_cl[rows_chg]
        self.obs[rows_chg, self.cp0 + CP_SIZE * ck_chg + 2] = (
            self.cp_charge[rows_chg, ck_chg] / self.charge_scale[rows_chg]
        )
        # ---- rewards (reward.stage_reward, case by case)
        with np.errstate(divide="ignore", invalid="ignore"):
            clock, util = self.t_d, self.utility
            if cfg.kind == "rate":  # gain - rho x elapsed; a failure takes back what was paid
                rho, elapsed = self.rate, self.t_d - start
                r_obs = self.zeta[poi] * nu - rho * elapsed
                r_chg = r_end = 0.0 - rho * elapsed
                r_fail = -self.paid - cfg.rate_failure
            elif cfg.kind == "sparse":
                r_obs = r_chg = np.zeros(self.num_envs)
                r_end = np.where(clock > 0.0, util / clock, 0.0)
                r_fail = np.zeros(self.num_envs)
            else:
                eff = np.where(clock > 0.0, self.done * util / clock, 0.0)
                dt1 = np.maximum(1.0, fl + self.t_drone[row + (m + i) * nn + ck])
                de1 = gf * dt1
                lookahead_ok = (de1 + go * hi <= e_x) & (de1 <= cap / 2.0)
                xi1 = np.where(lookahead_ok, cfg.xi1_numerator / dt1, 0.0)
                ratio = np.where(fl > 0.0, tau_cl / fl, 0.0)
                r_obs = eff * (ratio + xi1)
                nxt = np.where(self.done < n, m + self.done, 0)
                dt2 = np.maximum(1.0, np.maximum(fl, ct)) + self.t_drone[row + ck * nn + nxt]
                floored = np.maximum(e_k, ARRIVAL_ENERGY_FLOOR * cap)
                r_chg = np.where(gf * fl >= cfg.xi2 * e_x, 0.0, eff * (cap / floored) * (tc_cl / dt2))
                r_end = np.where(clock > 0.0, cfg.xi4 * util / clock, 0.0)
                r_fail = cfg.xi3 * (n - self.sum_nu)
        if reset_ids is not None and reset_deps is not None:
            self.reset(reset_ids, reset_deps)
        self.refresh()
        # Case C: neither the next target nor any charging point is reachable.
        stranded = moved & ~self.can_observe & ~self.reach.any(axis=1)
        failed = depleted | stranded
        self.failed = self.failed | failed
        self.failure = np.where(
            depleted, FAILURE_DEPLETION, np.where(stranded, FAILURE_STRANDED, self.failure)
        ).astype(np.int8)
        terminated = failed | end_ok
        truncated = active & ~terminated & (self.stage >= self.max_stages)
        self.truncated = self.truncated | truncated
        reward = np.where(failed, r_fail, np.where(obs_ok, r_obs, np.where(end_ok, r_end, r_chg)))
        self.paid = np.where(active & ~failed, self.paid + reward, self.paid)
        case = np.where(failed, CASE_FAIL, np.where(observe, CASE_OBS, np.where(finish, CASE_END, CASE_CHG)))
        return {
            "reward": reward,
            "case": case,
            "tau": np.where(observe, tau_cl, 0.0),
            "charge_time": np.where(chg_ok, tc_cl, 0.0),
            "terminated": terminated,
            "truncated": truncated,
        }

    # ----------------------------------------------------------------------------- metrics
    def metrics(self, where: np.ndarray) -> dict[str, np.ndarray]:
        """SPEC 4 metrics of every env, in the layout a Gymnasium vector env gives infos.

        Each key holds a (B,) array, zero (``None`` for ``failure``/``deployment_id``) where
        ``where`` is False, and ``_key`` is ``where`` (Gymnasium's presence mask).
        """
        values: dict[str, np.ndarray] = {
            "objective": np.where(
                self.success & (self.t_d > 0.0), self.utility / np.where(self.t_d > 0.0, self.t_d, 1.0), 0.0
            ),
            "utility": self.utility,
            "total_time": self.t_d,
            "flight_time": self.flight_time,
            "observing_time": self.observing_time,
            "charging_time": self.charging_time,
            "waiting_time": self.waiting_time,
            "charging_stops": self.charging_stops,
            "success": self.success,
            "failed": self.failed,
            "truncated": self.truncated,
            "stages": self.stage,
        }
        out: dict[str, np.ndarray] = {}
        for key, value in values.items():
            out[key] = np.where(where, value, np.zeros((), dtype=value.dtype))
            out[f"_{key}"] = where.copy()
        failure = FAILURE_NAMES[self.failure]
        failure[~where] = None
        ids = self.deployment_ids[self.dep]
        ids[~where] = None
        out["failure"], out["_failure"] = failure, where.copy()
        out["deployment_id"], out["_deployment_id"] = ids, where.copy()
        return out


class _AutoresetBatch:
    """Deployment draws, NEXT_STEP autoreset and reset options around a BatchedSimulator."""

    def __init__(
        self,
        num_envs: int,
        deployment: Deployment | str | None,
        scenario: str | None,
        split: str,
        deployments: Sequence[Deployment] | None,
        reward: str,
        reward_config: RewardConfig | None,
        observation: str = "spec",
    ) -> None:
        self.num_envs = _check_num_envs(num_envs)
        check_observation(observation)
        self.deployments = resolve_deployments(deployment, scenario, split, deployments)
        for k, d in enumerate(self.deployments):  # as the single env: an infeasible one is refused
            check_feasible(d, "deployment" if deployment is not None else f"deployments[{k}]")
        self.reward_config = resolve_reward(reward, reward_config)
        self.sim = BatchedSimulator(self.deployments, self.num_envs, self.reward_config, observation)
        self.sampler = DeploymentSampler(self.num_envs, len(self.deployments))
        self.autoreset = np.zeros(self.num_envs, dtype=bool)
        self.started = False
        self._index = {d.id: k for k, d in enumerate(self.deployments)}

    def set_rate(self, rate: float) -> None:
        """rho of ``reward="rate"`` for every env (``DroneChargerParallelEnv.set_rate``)."""
        if self.reward_config.kind != "rate":
            raise ConfigError(
                f"set_rate needs reward='rate'; this env's reward is {self.reward_config.kind!r}."
            )
        self.sim.set_rate(rate)

    def _chosen(self, chosen: Any) -> int:
        """Index of ``options["deployment"]`` among this env's deployments (tables are fixed)."""
        d = get_deployment(chosen) if isinstance(chosen, str) else chosen
        sim = self.sim
        if not isinstance(d, Deployment) or (d.n, d.m) != (sim.n, sim.m):
            raise ConfigError(
                f"options['deployment'] ({_short(chosen)}) must be a Deployment (or standard id) with "
                f"n={sim.n}, m={sim.m}."
            )
        k = self._index.get(d.id)
        if k is not None and (self.deployments[k] is d or self.deployments[k].to_dict() == d.to_dict()):
            return k
        raise ConfigError(
            f"options['deployment'] ({d.id!r}) must be one of this vector env's deployments "
            "(its tables are built once); pass it in deployments= to use it."
        )

    def reset(self, seed: int | Sequence[int | None] | None, options: dict[str, Any] | None) -> np.ndarray:
        """Reset (all, or ``options["reset_mask"]``); returns the ids of the reset envs."""
        b = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * b
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            # env i is the single env seeded seed + i, which takes seeds in [0, 2**32) only
            seeds = [check_seed(seed)] + [check_seed(int(seed) + k, f"seed + {k}") for k in range(1, b)]
        elif isinstance(seed, (list, tuple)):
            if len(seed) != b:
                raise ConfigError(f"seed list length ({len(seed)}) must equal num_envs ({b}).")
            seeds = [None if s is None else check_seed(s, f"seed[{k}]") for k, s in enumerate(seed)]
        else:
            raise ConfigError(f"seed ({_short(seed)}) must be None, an int or a list of num_envs ints/None.")
        if options is not None and not isinstance(options, dict):
            raise ConfigError(f"options ({_short(options)}) must be a dict or None.")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            env_ids = np.arange(b)
        else:
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (b,):
                raise ConfigError(
                    f"options['reset_mask'] ({_short(mask)}) must be a bool array of shape ({b},)."
                )
            if not mask.any():
                raise ConfigError("options['reset_mask'] must select at least one env.")
            env_ids = np.flatnonzero(mask)
        self.sampler.seed(env_ids, [seeds[k] for k in env_ids.tolist()])
        chosen = options.get("deployment")
        if chosen is None:
            dep_ids = self.sampler.draw(env_ids)
        else:
            dep_ids = np.full(env_ids.size, self._chosen(chosen), dtype=np.int64)
        self.sim.reset(env_ids, dep_ids)
        self.sim.refresh()
        self.autoreset[env_ids] = False
        self.started = True
        return env_ids

    def state_dict(self, env_ids: Sequence[int] | None = None) -> dict[str, Any]:
        ids = np.arange(self.num_envs) if env_ids is None else np.asarray(env_ids, dtype=np.int64)
        if ids.ndim != 1 or ids.size == 0 or ((ids < 0) | (ids >= self.num_envs)).any():
            raise ConfigError(
                f"env_ids ({_short(env_ids)}) must be a non-empty list of env indices in [0, {self.num_envs})."
            )
        if not self.started:
            raise ConfigError("state_dict() called before reset(): there is no state yet.")
        return {
            "deployments": [d.id for d in self.deployments],
            "num_envs": int(ids.size),
            "sim": self.sim.state_dict(ids),
            "autoreset": self.autoreset[ids].copy(),
            "sampler": self.sampler.state_dict(ids.tolist()),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["num_envs"] != self.num_envs or list(state["deployments"]) != [
            d.id for d in self.deployments
        ]:
            raise ConfigError(
                f"env state of {state['num_envs']} envs on {len(state['deployments'])} deployments does not fit "
                f"this env ({self.num_envs} envs on {len(self.deployments)} deployments, or other ones)."
            )
        self.sim.load_state_dict(state["sim"])
        self.autoreset = np.asarray(state["autoreset"], dtype=bool).copy()
        self.sampler.load_state_dict(state["sampler"])
        self.started = True

    def step(
        self, a: np.ndarray, tau: np.ndarray, ck: np.ndarray, tau_c: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """One stage in every env that did not just end; those reset instead (NEXT_STEP)."""
        if not self.started:
            raise RuntimeError("step() called before reset(); call reset() first.")
        restart = self.autoreset
        active = ~restart
        restart_ids = np.flatnonzero(restart)
        result = self.sim.step(a, tau, ck, tau_c, active, restart_ids, self.sampler.draw(restart_ids))
        result["reward"][restart_ids] = 0.0
        self.autoreset = result["terminated"] | result["truncated"]
        return result, active


def _discrete_part(values: Any, k: int, num_envs: int, active: np.ndarray, what: str) -> np.ndarray:
    arr = as_array(values, what)
    if arr.shape not in ((num_envs,), (num_envs, 1)):
        raise InvalidActionError(f"{what} must have shape ({num_envs},), got {arr.shape}.")
    if not np.issubdtype(arr.dtype, np.integer) or arr.dtype == np.bool_:
        raise InvalidActionTypeError(f"{what} (dtype {arr.dtype}) must be integers in [0, {k}).")
    arr = arr.reshape(num_envs)
    bad = active & ((arr < 0) | (arr >= k))  # before the cast: a uint64 2**63 would wrap negative
    if bad.any():
        e = int(np.flatnonzero(bad)[0])
        raise InvalidActionError(f"{what} of env {e} ({int(arr[e])}) must be in [0, {k}).")
    return np.where(active, arr.astype(np.int64, copy=False), 0)


def _continuous_part(values: Any, num_envs: int, active: np.ndarray, what: str) -> np.ndarray:
    arr = as_array(values, what)
    if arr.shape not in ((num_envs,), (num_envs, 1)):
        raise InvalidActionError(f"{what} must have shape ({num_envs}, 1) or ({num_envs},), got {arr.shape}.")
    if arr.dtype.kind not in "fiu":  # not bool, complex, str or object
        raise InvalidActionTypeError(f"{what} (dtype {arr.dtype}) must be real numbers.")
    arr = arr.reshape(num_envs).astype(np.float64, copy=False)
    bad = active & ~np.isfinite(arr)
    if bad.any():
        e = int(np.flatnonzero(bad)[0])
        raise InvalidActionError(f"{what} of env {e} ({arr[e]}) must be finite.")
    return np.where(active, arr, 0.0)


def _pair(action: Any, what: str) -> tuple[Any, Any]:
    if isinstance(action, (tuple, list)) and len(action) == 2:
        return action[0], action[1]
    raise InvalidActionTypeError(f"{what} ({type(action).__name__}) must be a pair (discrete, continuous).")


class JointVectorEnv(VectorEnv):
    """B joint single-agent envs (SPEC 7) stepped in arrays: ``Joint-v1``'s vector entry point.

    ## Description
    The same env as ``JointEnv`` (and so ``DroneChargerParallelEnv``), batched: one step
    is one stage in each of ``num_envs`` environments, each on its own deployment.

    ## Action Space
    ``Tuple(MultiDiscrete([2m] * B), Box(0, 10, (B, 1)))``: per env ``a_dis = m * a +
    c_k`` and the time (tau when observing, tau~ when charging), clipped as in SPEC 3.
    Discrete parts out of range, non-integer dtypes and non-finite times raise.

    ## Observation Space
    ``Box(0, high, (B, 10 + 6 + 5n + 3m), float32)``, rows as ``JointEnv``'s
    (``observation="relative"``: ``3 + 3m`` more columns, as the single env's).

    ## Rewards
    As the single env (``reward="paper"``, ``"sparse"`` or ``"rate"``, ``reward_config``).
    ``set_rate(rho)`` sets rho of the rate reward for every env at once (``rate`` reads it).

    ## Starting State
    Both vehicles at the depot; env ``i``'s deployment drawn from its own RNG (seeded
    ``seed + i``), as sub-env ``i`` of ``make_vec(..., vectorization_mode="sync")``.

    ## Episode End
    As the single env; NEXT_STEP autoreset: the step after an episode ends resets that env
    (reward 0, not terminated/truncated, its action ignored). ``info["metrics"]`` holds
    (B,) arrays with a ``_key`` presence mask, set where the episode ended this step.
    ``info["action_mask"]`` and ``action_masks()`` are the (B, 2m) int8 mask.

    ## Arguments
    ``num_envs``; ``deployment`` | ``scenario`` + ``split`` | ``deployments``; ``reward``;
    ``reward_config``; ``observation``. ``render_mode`` must be None (use the single env to render).

    ## Version History
    * v1: first version (SPEC v1).
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        deployment: Deployment | str | None = None,
        scenario: str | None = None,
        split: str = "train",
        deployments: Sequence[Deployment] | None = None,
        reward: str = "paper",
        reward_config: RewardConfig | None = None,
        render_mode: str | None = None,
        observation: str = "spec",
    ) -> None:
        if render_mode is not None:
            raise ConfigError(f"render_mode ({_short(render_mode)}) must be None for the vector env.")
        self.render_mode = None
        self._batch = _AutoresetBatch(
            num_envs, deployment, scenario, split, deployments, reward, reward_config, observation
        )
        self.num_envs = self._batch.num_envs
        sim = self._batch.sim
        self.n, self.m = sim.n, sim.m
        self.observation = sim.observation
        params = self._batch.deployments[0].params
        self.time_high = max(max(params.tau_max_choices), params.max_charge_time)
        self.single_observation_space = observation_space(self.n, self.m, self.observation)
        self.single_action_space = hybrid_space(2 * self.m, 0.0, self.time_high)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = dict(type(self).metadata)

    @property
    def deployments(self) -> list[Deployment]:
        return self._batch.deployments

    @property
    def sim(self) -> BatchedSimulator:
        """The batched state (read it; do not write it)."""
        return self._batch.sim

    @property
    def observations(self) -> np.ndarray:
        """A copy of every env's current observation (after an auto-reset, the new episode's): what a
        learner resuming or cutting a step reads instead of the batched state."""
        return self._batch.sim.obs.copy()

    @property
    def reward_config(self) -> RewardConfig:
        """The reward option the envs were built with."""
        return self._batch.sim.reward_cfg

    @property
    def sampler(self) -> DeploymentSampler:
        """The per-env deployment draws (``state_dict()`` / ``load_state_dict()`` for checkpoints)."""
        return self._batch.sampler

    @property
    def rate(self) -> float:
        """rho of the rate reward (utility per time unit), shared by every env."""
        return self.sim.rate

    def set_rate(self, rate: float) -> None:
        """Set rho of ``reward="rate"`` for every env, from the next step on (a learner's Dinkelbach
        update, e.g. the mean objective of its recent episodes)."""
        self._batch.set_rate(rate)

    def state_dict(self, env_ids: Sequence[int] | None = None) -> dict[str, Any]:
        """The whole state of the envs (all, or ``env_ids`` in that order), episodes in progress
        included: every per-env array of the batched state, the autoreset flags and the deployment
        draws. numpy arrays and plain values (a checkpoint converts the arrays to tensors).
        ``load_state_dict`` of a ``JointVectorEnv`` of ``len(env_ids)`` envs on the same deployments
        continues exactly where these envs are (the observation is ``sim.obs``, the mask
        ``action_masks()``)."""
        return self._batch.state_dict(env_ids)

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore ``state_dict()``'s state (same number of envs, same deployment list)."""
        self._batch.load_state_dict(state)

    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        env_ids = self._batch.reset(seed, options)
        present = np.zeros(self.num_envs, dtype=bool)
        present[env_ids] = True
        mask = self.sim.joint_mask()
        mask[~present] = 0
        return self.sim.obs.copy(), {"action_mask": mask, "_action_mask": present}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        a_dis, a_con = _pair(actions, "actions")
        b, m = self.num_envs, self.m
        active = ~self._batch.autoreset
        a_dis = _discrete_part(a_dis, 2 * m, b, active, "joint discrete action")
        a_con = _continuous_part(a_con, b, active, "joint continuous action")
        a = a_dis // m
        observing = a == 1
        result, active = self._batch.step(
            a, np.where(observing, a_con, 0.0), a_dis % m, np.where(observing, 0.0, a_con)
        )
        ended = result["terminated"] | result["truncated"]
        infos: dict[str, Any] = {"action_mask": self.sim.joint_mask(), "_action_mask": np.ones(b, dtype=bool)}
        if active.any():
            drone = np.stack([a, result["tau"]], axis=1).astype(np.float64)
            charger = np.stack([a_dis % m, result["charge_time"]], axis=1).astype(np.float64)
            drone[~active] = 0.0
            charger[~active] = 0.0
            infos["applied_action"] = {
                DRONE: drone,
                CHARGER: charger,
                f"_{DRONE}": active,
                f"_{CHARGER}": active,
            }
            infos["_applied_action"] = active
            case = CASE_NAMES[result["case"]]
            case[~active] = None
            infos["case"], infos["_case"] = case, active
        if ended.any():
            infos["metrics"], infos["_metrics"] = self.sim.metrics(ended), ended
        return (
            self.sim.obs.copy(),
            result["reward"],
            result["terminated"],
            result["truncated"],
            infos,
        )

    def action_masks(self) -> np.ndarray:
        """(B, 2m) int8 mask over the joint discrete actions: the step's ``info["action_mask"]``."""
        return self.sim.joint_mask()

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release: no subprocesses, no renderer."""


class _JointVectorAdapter(VectorEnv):
    """A ``JointVectorEnv`` behind another single-env action space: the batched counterpart of
    ``joint.DiscreteJointActions`` / ``BoxJointActions``. ``step`` maps the (B, ...) actions to
    joint actions in arrays (the maps those wrappers call, ``joint.discrete_to_hybrid`` /
    ``joint.box_to_hybrid``), steps the joint env and renames the infos' masks as the wrappers do.
    The actions of envs being autoreset this step are ignored (not validated), as in the joint env.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, **env_kwargs: Any) -> None:
        self.joint = JointVectorEnv(num_envs=num_envs, **env_kwargs)
        """The batched joint env (SPEC 7) this adapter steps."""
        self.num_envs = self.joint.num_envs
        self.n, self.m = self.joint.n, self.joint.m
        self.render_mode = None
        self.single_observation_space = self.joint.single_observation_space
        self.observation_space = self.joint.observation_space
        self.metadata = dict(type(self).metadata)

    def _set_action_space(self, single: spaces.Space) -> None:
        self.single_action_space = single
        self.action_space = batch_space(single, self.num_envs)

    @property
    def deployments(self) -> list[Deployment]:
        return self.joint.deployments

    @property
    def sim(self) -> BatchedSimulator:
        """The batched state (read it; do not write it)."""
        return self.joint.sim

    @property
    def rate(self) -> float:
        return self.joint.rate

    def set_rate(self, rate: float) -> None:
        """``JointVectorEnv.set_rate``."""
        self.joint.set_rate(rate)

    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.joint.reset(seed=seed, options=options)
        return obs, self._info(info)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        active = ~self.joint._batch.autoreset
        obs, reward, terminated, truncated, info = self.joint.step(self._to_joint(actions, active))
        return obs, reward, terminated, truncated, self._info(info)

    def _to_joint(self, actions: Any, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _info(self, info: dict[str, Any]) -> dict[str, Any]:
        """The 2m mask moves to ``joint_action_mask`` (both adapters, as the single-env wrappers)."""
        info["joint_action_mask"] = info.pop("action_mask")
        info["_joint_action_mask"] = info.pop("_action_mask")
        return info

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release."""


class JointDiscreteVectorEnv(_JointVectorAdapter):
    """B ``DiscreteJointActions`` envs in arrays: ``JointDiscrete-v1``'s vector entry point.

    Action space ``MultiDiscrete([2m * len(times)] * B)`` (index = len(times) * a_dis + t, times
    default {4, 6, 8}); ``info["action_mask"]`` and ``action_masks()`` are the (B, 2m * len(times))
    int8 masks over it, ``info["joint_action_mask"]`` the (B, 2m) joint one. Other arguments
    as ``JointVectorEnv``; with the same seeds and actions it yields what
    ``make_vec("drone_charger_marl/JointDiscrete-v1", vectorization_mode="sync")`` yields.
    """

    def __init__(self, num_envs: int = 1, times: Sequence[float] = C.DQN_TIMES, **env_kwargs: Any) -> None:
        super().__init__(num_envs, **env_kwargs)
        self.times = check_times(times)
        self._set_action_space(spaces.Discrete(2 * self.m * len(self.times)))

    def _to_joint(self, actions: Any, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b, k = self.num_envs, 2 * self.m * len(self.times)
        arr = as_array(actions, "actions")
        if arr.shape not in ((b,), (b, 1)):
            raise InvalidActionError(f"actions must have shape ({b},), got {arr.shape}.")
        if not np.issubdtype(arr.dtype, np.integer) or arr.dtype == np.bool_:
            raise InvalidActionTypeError(f"actions (dtype {arr.dtype}) must be integers in [0, {k}).")
        return discrete_to_hybrid(np.where(active, arr.reshape(b), 0), self.m, self.times)

    def _info(self, info: dict[str, Any]) -> dict[str, Any]:
        info = super()._info(info)
        info["action_mask"] = discrete_mask(info["joint_action_mask"], len(self.times))
        info["_action_mask"] = info["_joint_action_mask"].copy()
        return info

    def action_masks(self) -> np.ndarray:
        """(B, 2m * len(times)) int8 mask over the discrete actions: ``info["action_mask"]``."""
        return discrete_mask(self.joint.action_masks(), len(self.times))


class JointBoxVectorEnv(_JointVectorAdapter):
    """B ``BoxJointActions`` envs in arrays: ``JointBox-v1``'s vector entry point.

    Action space ``Box(-1, 1, (B, 2))``: u[0] evenly discretised into the 2m joint actions, u[1]
    affinely onto the chosen action's time range. No ``action_mask`` (a Box has none; no
    ``action_masks()``); ``info["joint_action_mask"]`` is the (B, 2m) joint mask. With the same
    seeds and actions it yields what ``make_vec("drone_charger_marl/JointBox-v1",
    vectorization_mode="sync")`` yields.
    """

    def __init__(self, num_envs: int = 1, **env_kwargs: Any) -> None:
        super().__init__(num_envs, **env_kwargs)
        self.obs_range, self.charge_range = box_ranges(self.deployments[0].params)
        self._set_action_space(spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32))

    def _to_joint(self, actions: Any, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b = self.num_envs
        arr = as_array(actions, "actions")
        if arr.shape != (b, 2):
            raise InvalidActionError(f"actions must have shape ({b}, 2), got {arr.shape}.")
        if arr.dtype.kind not in "fiu":  # not bool, complex, str or object
            raise InvalidActionTypeError(f"actions (dtype {arr.dtype}) must be real numbers.")
        arr = np.where(active[:, None], arr.astype(np.float64, copy=False), 0.0)
        return box_to_hybrid(arr, self.m, self.obs_range, self.charge_range)


class ParallelVectorEnv:
    """B two-agent envs in arrays: the batched ``DroneChargerParallelEnv`` for MARL learners.

    ``reset(seed=...)`` returns ``({agent: (B, obs)}, {agent: {"action_mask": ...}})``;
    ``step({"drone_0": (a, tau), "charger_0": (c_k, tau~)})`` takes per-agent pairs of (B,)
    discrete and (B,) or (B, 1) continuous arrays and returns ``(obs, rewards,
    terminations, truncations, infos)`` as dicts of (B,) arrays keyed by agent. Rules,
    seeding, deployment draws and NEXT_STEP autoreset are those of ``JointVectorEnv``:
    env ``i`` behaves as a ``DroneChargerParallelEnv`` reset with ``seed + i`` and reset
    again (no seed) on the step after each episode end. Infos per agent: ``action_mask``
    (drone (B, 2), charger (B, m), int8), and on stepped envs ``applied_action`` (B, 2),
    ``case``; ``metrics`` (arrays with ``_key`` masks) where an episode ended.
    """

    metadata = {"name": "drone_charger_v1_vector", "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        deployment: Deployment | str | None = None,
        scenario: str | None = None,
        split: str = "train",
        deployments: Sequence[Deployment] | None = None,
        reward: str = "paper",
        reward_config: RewardConfig | None = None,
        observation: str = "spec",
    ) -> None:
        self._batch = _AutoresetBatch(
            num_envs, deployment, scenario, split, deployments, reward, reward_config, observation
        )
        self.num_envs = self._batch.num_envs
        sim = self._batch.sim
        self.n, self.m = sim.n, sim.m
        self.observation = sim.observation
        self.possible_agents = list(AGENTS)
        self.agents = list(AGENTS)
        self._obs_space = observation_space(self.n, self.m, self.observation)
        params = self._batch.deployments[0].params
        self._action_spaces = {
            DRONE: drone_action_space(params),
            CHARGER: charger_action_space(self.m, params),
        }

    def observation_space(self, agent: str) -> spaces.Box:
        """Per-env observation space of ``agent`` (rows of the batched arrays)."""
        self._check_agent(agent)
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Tuple:
        """Per-env action space of ``agent``."""
        self._check_agent(agent)
        return self._action_spaces[agent]

    def _check_agent(self, agent: str) -> None:
        if agent not in AGENTS:
            raise ConfigError(f"agent ({_short(agent)}) must be one of {list(AGENTS)}.")

    @property
    def deployments(self) -> list[Deployment]:
        return self._batch.deployments

    @property
    def sim(self) -> BatchedSimulator:
        return self._batch.sim

    @property
    def rate(self) -> float:
        return self.sim.rate

    def set_rate(self, rate: float) -> None:
        """``JointVectorEnv.set_rate``."""
        self._batch.set_rate(rate)

    def state(self) -> np.ndarray:
        """(B, obs) joint state (the same vector both agents observe)."""
        return self.sim.obs.copy()

    def _masks(self) -> dict[str, dict[str, Any]]:
        return {
            DRONE: {"action_mask": self.sim.drone_mask()},
            CHARGER: {"action_mask": self.sim.reach.astype(np.int8)},
        }

    def reset(
        self, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        self._batch.reset(seed, options)
        obs = self.sim.obs
        return {DRONE: obs.copy(), CHARGER: obs.copy()}, self._masks()

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[
        dict[str, np.ndarray],
        dict[str, np.ndarray],
        dict[str, np.ndarray],
        dict[str, np.ndarray],
        dict[str, dict[str, Any]],
    ]:
        if not isinstance(actions, dict):
            raise InvalidActionTypeError(
                f"actions ({type(actions).__name__}) must be a dict {{agent: action}}."
            )
        missing = [agent for agent in AGENTS if agent not in actions]
        if missing:
            raise InvalidActionError(f"actions must hold both agents {list(AGENTS)}; missing {missing}.")
        extra = [key for key in actions if key not in AGENTS]
        if extra:
            raise InvalidActionError(
                f"actions key {_short(extra[0])} is not an agent; actions must hold exactly {list(AGENTS)}."
            )
        b = self.num_envs
        active = ~self._batch.autoreset
        a, tau = _pair(actions[DRONE], f"action of {DRONE}")
        ck, tau_c = _pair(actions[CHARGER], f"action of {CHARGER}")
        a = _discrete_part(a, 2, b, active, f"discrete action of {DRONE}")
        tau = _continuous_part(tau, b, active, f"continuous action of {DRONE}")
        ck = _discrete_part(ck, self.m, b, active, f"discrete action of {CHARGER}")
        tau_c = _continuous_part(tau_c, b, active, f"continuous action of {CHARGER}")
        result, active = self._batch.step(a, tau, ck, tau_c)
        infos = self._masks()
        applied = {
            DRONE: np.stack([a, result["tau"]], axis=1).astype(np.float64),
            CHARGER: np.stack([ck, result["charge_time"]], axis=1).astype(np.float64),
        }
        case = CASE_NAMES[result["case"]]
        case[~active] = None
        ended = result["terminated"] | result["truncated"]
        metrics = self.sim.metrics(ended) if ended.any() else None
        for agent in AGENTS:
            applied[agent][~active] = 0.0
            info = infos[agent]
            info["applied_action"], info["case"], info["stepped"] = applied[agent], case.copy(), active
            if metrics is not None:
                info["metrics"] = metrics if agent == DRONE else {k: v.copy() for k, v in metrics.items()}
        obs = self.sim.obs
        r, term, trunc = result["reward"], result["terminated"], result["truncated"]
        return (
            {DRONE: obs.copy(), CHARGER: obs.copy()},
            {DRONE: r, CHARGER: r.copy()},
            {DRONE: term, CHARGER: term.copy()},
            {DRONE: trunc, CHARGER: trunc.copy()},
            infos,
        )

    def close(self) -> None:
        """Nothing to release."""
