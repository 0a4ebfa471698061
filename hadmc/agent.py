"""HaDMC as an off-policy agent: latent actor + twin critic (TD3) on top of the action decoder."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch

from baselines.common.networks import TwinCritic, kaiming_init
from baselines.common.replay import ReplayBuffer
from baselines.common.seeding import Generators
from baselines.common.splits import train_eval_split
from baselines.common.td3 import TD3, TD3Hyperparameters
from baselines.common.time_map import TimeMap
from drone_charger_marl.joint import JointEnv
from hadmc.config import HaDMCConfig
from hadmc.decoder import ActionDecoder
from hadmc.networks import LatentActor


def build_decoder(cfg: HaDMCConfig, obs_dim: int, m: int, generator: torch.Generator) -> ActionDecoder:
    """The N(0, 1)-clipped table and, unless HaDMC-AAE, a Kaiming-initialised AAE."""
    cond_dim = cfg.kappa1 + obs_dim if cfg.mutual_learning else 0
    decoder = ActionDecoder(
        2 * m, cfg.kappa1, cfg.kappa2, cfg.decoder_hidden, cond_dim, cfg.uses_aae, generator
    )
    if decoder.aae is not None:
        kaiming_init(decoder.aae, generator)
    return decoder


def build_actor(cfg: HaDMCConfig, obs_dim: int, generator: torch.Generator) -> LatentActor:
    actor = LatentActor(obs_dim, cfg.kappa1, cfg.x_dim, cfg.hidden)
    kaiming_init(actor, generator)
    return actor


def build_critic(cfg: HaDMCConfig, obs_dim: int, generator: torch.Generator) -> TwinCritic:
    """TD3's twin critic on (s, [z, x])."""
    critic = TwinCritic(obs_dim, cfg.kappa1 + cfg.x_dim, cfg.hidden)
    kaiming_init(critic, generator)
    return critic


def decode_action(
    cfg: HaDMCConfig, decoder: ActionDecoder, ranges: TimeMap, latent: np.ndarray, mask: np.ndarray | None
) -> tuple[int, float]:
    """Latent [z, x] -> (a_dis, time): the allowed row nearest z (the env's joint mask), and
    a_con decoded from x and mapped to that a_dis's time range."""
    a_dis, u = decoder.decode_one(latent, mask, cfg.kappa1)
    return a_dis, ranges.to_time(a_dis, u)


class HaDMCAgent:
    """Acts with latent actions decoded into joint hybrid actions; learns with TD3 on (s, [z, x])."""

    def __init__(
        self, cfg: HaDMCConfig, obs_dim: int, ranges: TimeMap, gens: Generators, device: torch.device
    ) -> None:
        self.cfg, self.ranges, self.gens, self.device = cfg, ranges, gens, device
        self.obs_dim = obs_dim
        self.latent_dim = cfg.kappa1 + cfg.x_dim
        self.decoder = build_decoder(cfg, obs_dim, ranges.m, gens.torch).to(device)
        hp = TD3Hyperparameters(
            actor_lr=cfg.lr,
            critic_lr=cfg.lr,
            gamma=cfg.gamma,
            tau=cfg.tau,
            policy_delay=cfg.policy_delay,
            target_noise=cfg.target_noise,
            target_noise_clip=cfg.target_noise_clip,
        )
        actor = build_actor(cfg, obs_dim, gens.torch)
        critic = build_critic(cfg, obs_dim, gens.torch)
        self.td3 = TD3(actor, critic, hp, gens.torch, device)

    def new_replay(self, capacity: int) -> ReplayBuffer:
        """R_mu: transitions (s, [z, x], r, s', done)."""
        return ReplayBuffer(capacity, self.obs_dim, self.latent_dim)

    @torch.inference_mode()
    def latent(self, obs: np.ndarray) -> np.ndarray:
        return self.td3.actor(torch.as_tensor(obs, device=self.device).unsqueeze(0))[0].cpu().numpy()

    @torch.inference_mode()
    def latents(self, obs: np.ndarray) -> np.ndarray:
        """The actor's latents of a (B, obs_dim) batch, one forward pass."""
        return self.td3.actor(torch.as_tensor(obs, device=self.device)).cpu().numpy()

    def to_env_action(self, latent: np.ndarray, mask: np.ndarray | None) -> tuple[int, np.ndarray]:
        a_dis, time = decode_action(self.cfg, self.decoder, self.ranges, latent, mask)
        return a_dis, np.array([time], dtype=np.float32)

    def explore(self, obs: np.ndarray, mask: np.ndarray) -> tuple[tuple[int, np.ndarray], np.ndarray]:
        """Gaussian noise sigma on every element of z and x, clipped back to [-1, 1]; the noisy
        latent is what R_mu stores (Algorithm 1: the tuple <s, z, x, r, s'>)."""
        latent = self.latent(obs)
        noise = self.gens.numpy.normal(0.0, self.cfg.exploration_noise, size=latent.shape)
        latent = np.clip(latent + noise, -1.0, 1.0).astype(np.float32)
        return self.to_env_action(latent, mask), latent

    def explore_batch(
        self, obs: np.ndarray, masks: np.ndarray
    ) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
        """``explore`` in B envs at once (the vector env): ((B,) a_dis, (B, 1) times), (B, L) latents."""
        latent = self.latents(obs)
        noise = self.gens.numpy.normal(0.0, self.cfg.exploration_noise, size=latent.shape)
        latent = np.clip(latent + noise, -1.0, 1.0).astype(np.float32)
        a_dis, u = self.decoder.decode_batch(latent, masks, self.cfg.kappa1)
        times = self.ranges.to_times(a_dis, u).astype(np.float32)[:, None]
        return (a_dis, times), latent

    def greedy(self, obs: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
        return self.to_env_action(self.latent(obs), mask)

    def update(self, replay: ReplayBuffer) -> dict[str, float]:
        """One TD3 step on a mini-batch of b_mu tuples."""
        return self.td3.update(replay.sample(self.cfg.batch_size, self.gens.numpy, self.device))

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
    obs_dim: int


def build_for_scenario(
    cfg: HaDMCConfig, scenario: str, gens: Generators, device: torch.device
) -> ScenarioSetup:
    """The train split's joint env with the paper's reward (held-out deployments set aside) and an
    agent whose time ranges come from the first training deployment (a scenario's share them)."""
    train, held_out = train_eval_split(scenario, cfg.eval_deployments)
    env = JointEnv(deployments=train, reward="paper")
    obs_dim = int(env.observation_space.shape[0])
    ranges = TimeMap.from_params(env.m, train[0].params)
    agent = HaDMCAgent(cfg, obs_dim, ranges, gens, device)
    return ScenarioSetup(agent, env, train, held_out, ranges, obs_dim)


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
