"""HaDMC as an off-policy agent: latent actor + twin critic (TD3) on top of the action decoder."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from baselines.common.networks import TwinCritic, kaiming_init
from baselines.common.replay import ReplayBuffer
from baselines.common.seeding import Generators
from baselines.common.splits import train_eval_split
from baselines.common.td3 import TD3, TD3Hyperparameters
from baselines.common.time_map import TimeMap
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import JointEnv
from hadmc.canonical import env_rows
from hadmc.config import HaDMCConfig
from hadmc.decoder import ActionDecoder, forbid_idle_rendezvous, nearest_action
from hadmc.feature_replay import FeatureReplayBuffer
from hadmc.features import DecisionFeatures
from hadmc.networks import FeatureTwinCritic, LatentActor, RowFeatureTwinCritic
from hadmc.shield import Shield, Visits


def build_decoder(cfg: HaDMCConfig, obs_dim: int, m: int, generator: torch.Generator) -> ActionDecoder:
    """Table (N(0,1) clipped, or ``table_code``'s rows) and, unless HaDMC-AAE, a Kaiming-initialised AAE."""
    cond_dim = cfg.kappa1 + obs_dim if cfg.mutual_learning else 0
    decoder = ActionDecoder(
        2 * m,
        cfg.kappa1,
        cfg.kappa2,
        cfg.decoder_hidden,
        cond_dim,
        cfg.uses_aae,
        generator,
        cfg.table_code,
    )
    if decoder.aae is not None:
        kaiming_init(decoder.aae, generator)
    return decoder


def decode_action(
    cfg: HaDMCConfig,
    decoder: ActionDecoder,
    ranges: TimeMap,
    shield: Shield | None,
    latent: np.ndarray,
    mask: np.ndarray | None,
    obs: np.ndarray | None,
    visits: Visits | None = None,
) -> tuple[int, float]:
    """Latent [z, x] -> (a_dis, time): the env's mask refined by the learner options, then decoded.

    ``visits`` is the episode's memory for ``shield_memory`` (None: not used)."""
    visited = visits.update(obs, ranges.m) if visits is not None and obs is not None else None
    mask = refine_mask(cfg, ranges.m, shield, mask, obs, visited)
    if cfg.canonical_order and obs is not None:  # the table's rows in rank order, mapped back
        rows = table_env_rows(cfg, ranges.m, shield, obs)
        a_row, u = decoder.decode_one(latent, None if mask is None else mask[rows], cfg.kappa1)
        a_dis = int(rows[a_row])
    else:
        a_dis, u = decoder.decode_one(latent, mask, cfg.kappa1)
    time = ranges.to_time(a_dis, u)
    if cfg.full_observation and a_dis >= ranges.m:  # tau_max: the env clips to p_{i+1}'s own
        time = ranges.observe[1]
    if cfg.full_charge and a_dis < ranges.m:  # a full battery: the env caps tau~ there
        time = ranges.charge[1]
    if shield is not None and obs is not None:
        time = shield.clamp_time(obs, a_dis, time, visited)
    return a_dis, time


def table_env_rows(cfg: HaDMCConfig, m: int, shield: Shield | None, obs: np.ndarray) -> np.ndarray:
    """``canonical_order``: the env's joint action of each table row in rank order
    (``hadmc.canonical.env_rows``); key "grd" first finds its anchor, the lookahead point."""
    anchor = -1
    if cfg.canonical_key == "grd":
        if shield is None:
            raise ConfigError("canonical_key ('grd') needs the shield's constants; got shield None.")
        anchor = grd_point(obs, m, shield, now=False)
    return env_rows(obs, m, cfg.canonical_key, anchor)


def grd_point(obs: np.ndarray, m: int, shield: Shield, now: bool) -> int:
    """The charging point GRD charges at next if the drone observes on from ``obs``
    (``DecisionFeatures.charge_point``), or, with ``now``, at this stage (``charge_point_now``);
    -1 where it would not."""
    features = _anchor_features(len(obs), m, shield.area_size, shield.capacity, shield.tau_scale)
    find = features.charge_point_now if now else features.charge_point
    return int(find(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))[0])


@functools.lru_cache(maxsize=8)
def _anchor_features(
    obs_dim: int, m: int, area: float, capacity: float, tau_scale: float
) -> DecisionFeatures:
    return DecisionFeatures(obs_dim, m, area, capacity, tau_scale, lookahead=True)


def refine_mask(
    cfg: HaDMCConfig,
    m: int,
    shield: Shield | None,
    mask: np.ndarray | None,
    obs: np.ndarray | None,
    visited: np.ndarray | None = None,
) -> np.ndarray | None:
    """The env's joint mask with the options ``mask_idle_rendezvous`` and ``shield`` applied
    (``visited``: the charging points of ``shield_memory``, or None)."""
    if obs is None:
        return mask
    if shield is not None:  # first: charging in place may be the only way on from a dead end
        mask = shield.refine(obs, mask, visited, cfg.defer_charging)
        if cfg.grd_charge_point:
            mask = charge_at_grd_point(obs, mask, m, shield)
    if cfg.mask_idle_rendezvous:
        mask = forbid_idle_rendezvous(obs, mask, m)
    return mask


def charge_at_grd_point(
    obs: np.ndarray, mask: np.ndarray | None, m: int, shield: Shield
) -> np.ndarray | None:
    """``grd_charge_point``: the charge rows cut to the row of GRD's charging point in ``obs``
    (``DecisionFeatures.charge_point_now``). Unchanged where GRD would not charge now or the mask
    forbids its point (the two read the observation's energy with different tolerances)."""
    if mask is None or not mask[:m].any():
        return mask
    point = grd_point(obs, m, shield, now=True)
    if point < 0 or not mask[point]:
        return mask
    cut = np.array(mask, copy=True)
    cut[:m] = 0
    cut[point] = mask[point]
    return cut


def build_features(cfg: HaDMCConfig, obs_dim: int, constants: Shield | None) -> DecisionFeatures | None:
    """The decision features of ``cfg.decision_features`` (None when off); ``constants`` carries the
    deployment's physical constants that the observation does not (the shield's)."""
    if not cfg.decision_features:
        return None
    if constants is None:
        raise ConfigError(
            "config decision_features (True) needs the deployment's constants (a hadmc.shield.Shield); got None."
        )
    return DecisionFeatures(
        obs_dim,
        constants.m,
        constants.area_size,
        constants.capacity,
        constants.tau_scale,
        cfg.lookahead_features,
        cfg.canonical_order,
        cfg.canonical_key,
    )


def build_actor(
    cfg: HaDMCConfig, obs_dim: int, generator: torch.Generator, constants: Shield | None = None
) -> LatentActor:
    actor = LatentActor(obs_dim, cfg.kappa1, cfg.x_dim, cfg.hidden, build_features(cfg, obs_dim, constants))
    kaiming_init(actor, generator)
    if cfg.anchor_start:  # z's charger coordinates start at 0 (biases are 0 already): rank 0
        with torch.no_grad():
            actor.z_head.weight[1:].zero_()
    return actor


def build_critic(
    cfg: HaDMCConfig, obs_dim: int, generator: torch.Generator, constants: Shield | None, codes: np.ndarray
) -> TwinCritic:
    """TD3's twin critic for ``cfg`` (``codes``: the table's tanh(q), read with ``row_features``,
    whose table is frozen, so they are final when the agent is built)."""
    features = build_features(cfg, obs_dim, constants)
    action_dim = cfg.kappa1 + cfg.x_dim
    if features is None:
        critic = TwinCritic(obs_dim, action_dim, cfg.hidden)
    elif cfg.row_features:
        rows = torch.as_tensor(codes, dtype=torch.float32)
        critic = RowFeatureTwinCritic(features, rows, action_dim, cfg.hidden, cfg.row_temperature)
    else:
        critic = FeatureTwinCritic(features, action_dim, cfg.hidden)
    kaiming_init(critic, generator)
    return critic


@torch.no_grad()
def critic_choice(
    cfg: HaDMCConfig,
    critic: TwinCritic,
    codes: np.ndarray,
    ranges: TimeMap,
    shield: Shield | None,
    latent: np.ndarray,
    mask: np.ndarray | None,
    obs: np.ndarray,
    visits: Visits | None = None,
) -> np.ndarray:
    """``select_by_critic``: ``latent`` with z set to the code of the row, among those the refined
    mask allows (all where it allows none), with the highest Q1(s, [code, x]); decoded by
    ``decode_action`` as usual, it plays that row (``visits``' update is idempotent)."""
    visited = visits.update(obs, ranges.m) if visits is not None else None
    refined = refine_mask(cfg, ranges.m, shield, mask, obs, visited)
    if refined is not None and cfg.canonical_order:  # table row k acts as env action rows[k]
        refined = refined[table_env_rows(cfg, ranges.m, shield, obs)]
    allowed = np.flatnonzero(refined) if refined is not None and refined.any() else np.arange(len(codes))
    x = np.repeat(latent[None, cfg.kappa1 :], len(allowed), axis=0)
    device = next(critic.parameters()).device  # the agent's (--device), or the policy file's CPU
    candidates = torch.as_tensor(
        np.concatenate([codes[allowed], x], axis=1), dtype=torch.float32, device=device
    )
    features = getattr(critic, "features", None)
    if features is not None:  # once for the state, not once per candidate row (the same bits)
        obs = features.of_state(obs)
    state = torch.as_tensor(obs[None], dtype=torch.float32, device=device)
    best = int(allowed[int(critic.q1_value(state.expand(len(allowed), -1), candidates).argmax().cpu())])
    return np.concatenate([codes[best], latent[cfg.kappa1 :]]).astype(np.float32)


class HaDMCAgent:
    """Acts with latent actions decoded into joint hybrid actions; learns with TD3 on (s, [z, x])."""

    def __init__(
        self,
        cfg: HaDMCConfig,
        obs_dim: int,
        ranges: TimeMap,
        gens: Generators,
        device: torch.device,
        shield: Shield | None = None,
    ) -> None:
        """``shield`` is required when ``cfg.shield`` or ``cfg.decision_features`` (it carries the
        deployment's constants)."""
        if cfg.shield and shield is None:
            raise ConfigError(
                "config shield (True) needs the agent's shield argument (a hadmc.shield.Shield); got None."
            )
        self.cfg, self.ranges, self.gens, self.device = cfg, ranges, gens, device
        self.shield = shield if cfg.shield else None
        # shield_memory: exploring, evaluating (and demonstrated) episodes interleave, so one memory each
        self.visits = {s: Visits() for s in ("explore", "greedy", "demo")} if cfg.shield_memory else {}
        self.decoder = build_decoder(cfg, obs_dim, ranges.m, gens.torch).to(device)
        actor = build_actor(cfg, obs_dim, gens.torch, shield)
        critic = build_critic(cfg, obs_dim, gens.torch, shield, self.decoder.codes_np())
        self.features: DecisionFeatures | None = getattr(critic, "features", None)
        """The decision features every network reads (the critic's; the actor's compute the same),
        or None without ``decision_features``."""
        hp = TD3Hyperparameters(
            actor_lr=cfg.actor_lr or cfg.lr,
            critic_lr=cfg.lr,
            gamma=cfg.gamma,
            tau=cfg.tau,
            policy_delay=cfg.policy_delay,
            target_noise=cfg.target_noise,
            target_noise_clip=cfg.target_noise_clip,
            bc_alpha=cfg.bc_alpha,
            pretanh_penalty=cfg.pretanh_penalty,
        )
        self.td3 = TD3(actor, critic, hp, gens.torch, device)
        self.latent_dim = cfg.kappa1 + cfg.x_dim
        self.demonstrations: ReplayBuffer | None = None
        """The demonstrated transitions of ``cfg.demonstrations`` (set by the trainer), or None."""
        self.labeller: Callable[[], tuple[int, float] | None] | None = None
        """``cfg.demo_labels``: the demonstrator's joint action in the training env's current state
        (set by the trainer), or None."""
        self.obs_dim = obs_dim
        self.labels = ReplayBuffer(cfg.buffer_size, obs_dim, self.latent_dim) if cfg.demo_labels else None
        """The explored states with the demonstrator's latent action (only obs and action are used)."""

    def new_replay(self, capacity: int) -> ReplayBuffer:
        """A replay for this agent's transitions: with ``decision_features`` one that stores each
        state's features once (``hadmc.feature_replay``), so that updates need not compute them."""
        if self.features is None:
            return ReplayBuffer(capacity, self.obs_dim, self.latent_dim)
        return FeatureReplayBuffer(capacity, self.obs_dim, self.latent_dim, self.features)

    def latent_of(self, a_dis: int, time: float) -> np.ndarray:
        """A latent [z, x] that decodes to the joint action (a_dis, time) (``ActionDecoder.latent_of``)."""
        return self.decoder.latent_of(a_dis, self.ranges.to_unit(a_dis, time))

    @torch.inference_mode()
    def latent(self, obs: np.ndarray) -> np.ndarray:
        state = obs if self.features is None else self.features.of_state(obs)
        return self.td3.actor(torch.as_tensor(state, device=self.device).unsqueeze(0))[0].cpu().numpy()

    def to_env_action(
        self,
        latent: np.ndarray,
        mask: np.ndarray | None,
        obs: np.ndarray | None = None,
        stream: str = "greedy",
    ) -> tuple[int, np.ndarray]:
        visits = self.visits.get(stream)
        a_dis, time = decode_action(
            self.cfg, self.decoder, self.ranges, self.shield, latent, mask, obs, visits
        )
        return a_dis, np.array([time], dtype=np.float32)

    def explore(self, obs: np.ndarray, mask: np.ndarray) -> tuple[tuple[int, np.ndarray], np.ndarray]:
        """Gaussian noise sigma on every element of z and x, clipped back to [-1, 1].

        With ``random_action_prob`` > 0, that often the latent is instead a uniformly drawn allowed
        joint action's table row z = tanh(q[a]) (plus the same noise) and a uniform x.
        """
        eps = self.cfg.random_action_prob
        if eps > 0.0 and self.gens.numpy.random() < eps:
            visits = self.visits.get("explore")
            visited = visits.update(obs, self.ranges.m) if visits is not None else None
            mask = refine_mask(self.cfg, self.ranges.m, self.shield, mask, obs, visited)
            allowed = np.flatnonzero(mask) if mask.any() else np.arange(len(mask))
            a = int(self.gens.numpy.choice(allowed))
            z = self.decoder.codes_np()[self.table_row(a, obs)]
            x = self.gens.numpy.uniform(-1.0, 1.0, size=self.cfg.x_dim)
            latent = np.concatenate([z, x]).astype(np.float32)
        else:
            latent = self.latent(obs)
        if self.labels is not None and self.labeller is not None:
            label = self.labeller()
            if label is not None:
                self.labels.add(obs, self.latent_of(*label), 0.0, obs, 0.0)
        noise = self.gens.numpy.normal(0.0, self.cfg.exploration_noise, size=latent.shape)
        latent = np.clip(latent + noise, -1.0, 1.0).astype(np.float32)
        env_action = self.to_env_action(latent, mask, obs, "explore")
        if self.cfg.relabel_latent:
            latent = self.relabelled(latent, env_action[0], obs)
        return env_action, latent

    def table_row(self, a_dis: int, obs: np.ndarray) -> int:
        """The table row that stands for the env's joint action ``a_dis`` in ``obs`` (the same index
        but with ``canonical_order``, whose rows are in the state's rank order)."""
        if not self.cfg.canonical_order:
            return a_dis
        return int(np.flatnonzero(table_env_rows(self.cfg, self.ranges.m, self.shield, obs) == a_dis)[0])

    def relabelled(self, latent: np.ndarray, a_dis: int, obs: np.ndarray) -> np.ndarray:
        """``relabel_latent``: the stored latent with z set to the executed row's code where the mode says."""
        k1, codes, row = self.cfg.kappa1, self.decoder.codes_np(), self.table_row(a_dis, obs)
        if (
            self.cfg.relabel_latent == "inconsistent"
            and nearest_action(latent[:k1].astype(np.float64), codes, None) == row
        ):
            return latent
        out = latent.copy()
        out[:k1] = codes[row]
        return out

    def greedy(self, obs: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
        latent = self.latent(obs)
        if self.cfg.select_by_critic:
            codes, visits = self.decoder.codes_np(), self.visits.get("greedy")
            latent = critic_choice(
                self.cfg, self.td3.critic, codes, self.ranges, self.shield, latent, mask, obs, visits
            )
        return self.to_env_action(latent, mask, obs)

    def update(self, replay: ReplayBuffer) -> dict[str, float]:
        """One TD3 step on a replay batch (and, with demonstrations, a batch of them beside it)."""
        batch = self._as_features(replay.sample(self.cfg.batch_size, self.gens.numpy, self.device))
        if self.demonstrations is None:
            return self.td3.update(batch)
        demo = self.demonstrations.sample(self.cfg.demo_batch_size, self.gens.numpy, self.device)
        demo = self._as_features(demo)
        clone = None
        if self.labels is not None and len(self.labels) > 0:
            clone = self.labels.sample(self.cfg.demo_batch_size, self.gens.numpy, self.device)
        return self.td3.update(batch, demo, clone)

    def _as_features(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """A batch from any replay with its states as features (as ``new_replay``'s serve them),
        so that batches of both kinds concatenate."""
        features = self.features
        if features is None or batch["obs"].shape[1] == features.out_dim:
            return batch
        return {**batch, "obs": features(batch["obs"]), "next_obs": features(batch["next_obs"])}

    def state_dict(self) -> dict[str, Any]:
        return {"td3": self.td3.state_dict(), "decoder": self.decoder.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.td3.load_state_dict(state["td3"])
        self.decoder.load_state_dict(state["decoder"])
        self.decoder.refresh_cache()


@dataclasses.dataclass
class ScenarioSetup:
    """A HaDMC agent for a scenario's train split, with what it was built from."""

    agent: HaDMCAgent
    env: JointEnv
    train: list
    held_out: list
    ranges: TimeMap
    shield: Shield
    obs_dim: int


def build_for_scenario(
    cfg: HaDMCConfig, scenario: str, gens: Generators, device: torch.device
) -> ScenarioSetup:
    """The one recipe of the trainer and the experiments: the train split's joint env (held-out
    deployments set aside) and an agent whose time ranges and shield constants come from the first
    training deployment (a scenario's deployments share them)."""
    train, held_out = train_eval_split(scenario, cfg.eval_deployments)
    env = JointEnv(deployments=train, reward=cfg.reward)
    obs_dim = int(env.observation_space.shape[0])
    ranges = TimeMap.from_params(env.m, train[0].params)
    shield = Shield.from_params(env.m, train[0].params)
    agent = HaDMCAgent(cfg, obs_dim, ranges, gens, device, shield)
    return ScenarioSetup(agent, env, train, held_out, ranges, shield, obs_dim)


def exploring_transitions(agent: HaDMCAgent, env: JointEnv, steps: int, seed: int = 0) -> list[tuple]:
    """``steps`` transitions (obs, stored latent, env reward, next_obs, terminated) of ``agent``
    exploring ``env`` without learning, from ``env.reset(seed=seed)``: what benchmarks and tests
    fill a replay with."""
    out = []
    obs, info = env.reset(seed=seed)
    for _ in range(steps):
        env_action, stored = agent.explore(obs, info["action_mask"])
        next_obs, reward, term, trunc, info = env.step(env_action)
        out.append((obs, stored, float(reward), next_obs, float(term)))
        obs = next_obs
        if term or trunc:
            obs, info = env.reset()
    return out
