"""A trained HaDMC model as a leaderboard ``Policy`` on the two-agent ParallelEnv.

The policy file holds only what acting needs (actor, decoder with its latent bounds, the
config and the scenario's sizes), a few hundred kB, so reference checkpoints can ship with the
package; with ``select_by_critic`` it also holds the critic's Q1 (SR4: 1.4 MB). It acts from
observations and the env's masks only.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import torch

from baselines.common.checkpoint import load_checkpoint, save_checkpoint
from baselines.common.joint_policy import joint_to_parallel
from baselines.common.time_map import TimeMap
from drone_charger_marl import constants as C
from drone_charger_marl.env import DRONE, DroneChargerParallelEnv
from drone_charger_marl.errors import CheckpointError, ConfigError
from drone_charger_marl.joint import joint_mask
from hadmc.agent import build_actor, build_critic, build_decoder, critic_choice, decode_action
from hadmc.config import HaDMCConfig
from hadmc.shield import Shield, Visits

POLICY_KIND = "hadmc-policy"
TRAINING_ONLY = ("aae.encoder.", "aae.discriminator.")
"""Decoder weights that acting never uses (a_con = decoder(x)); left out of policy files."""
CRITIC_TRAINING_ONLY = ("q2.",)
"""Critic weights that acting never uses (``select_by_critic`` ranks the rows by Q1)."""


def _acting_part(state: dict[str, torch.Tensor], training_only: tuple[str, ...]) -> dict[str, torch.Tensor]:
    return {k: v.cpu() for k, v in state.items() if not k.startswith(training_only)}


def _load_acting_part(module: torch.nn.Module, state: dict[str, Any], training_only: tuple[str, ...]) -> None:
    """Load a state dict that may lack the ``training_only`` weights (and nothing else)."""
    missing, unexpected = module.load_state_dict(state, strict=False)
    if unexpected or any(not k.startswith(training_only) for k in missing):
        raise KeyError(f"weights missing {missing} or unexpected {unexpected}")


def save_policy(
    path: str | os.PathLike[str],
    cfg: HaDMCConfig,
    scenario: str,
    obs_dim: int,
    ranges: TimeMap,
    actor: torch.nn.Module,
    decoder: torch.nn.Module,
    shield: Shield,
    info: dict[str, Any],
    critic: torch.nn.Module | None = None,
) -> None:
    """``critic`` is needed (and stored) with ``cfg.select_by_critic`` only."""
    extra: dict[str, Any] = {}
    if cfg.select_by_critic:
        if critic is None:
            raise ConfigError(
                "config select_by_critic (True) needs the critic in the policy file; got critic None."
            )
        extra["critic"] = _acting_part(critic.state_dict(), CRITIC_TRAINING_ONLY)
    save_checkpoint(
        path,
        POLICY_KIND,
        {
            "config": cfg.to_dict(),
            "scenario": scenario,
            "obs_dim": obs_dim,
            "ranges": {"m": ranges.m, "observe": list(ranges.observe), "charge": list(ranges.charge)},
            "shield": shield.to_dict(),
            "actor": {k: v.cpu() for k, v in actor.state_dict().items()},
            "decoder": _acting_part(decoder.state_dict(), TRAINING_ONLY),
            "info": info,
            **extra,
        },
    )


class HaDMCPolicy:
    """Greedy latent action -> masked decode -> ``{drone_0: (a, [tau]), charger_0: (c_k, [tau~])}``."""

    def __init__(self, path: str | os.PathLike[str], scenario: str | None = None) -> None:
        data = load_checkpoint(path, (POLICY_KIND,))
        try:
            self.cfg = HaDMCConfig.from_dict(data["config"])
            self.scenario = str(data["scenario"])
            r = data["ranges"]
            self.ranges = TimeMap(int(r["m"]), tuple(r["observe"]), tuple(r["charge"]))
            gen = torch.Generator().manual_seed(0)  # weights are overwritten below
            # files written before the shield existed have no "shield" and both options off
            uses_constants = self.cfg.shield or self.cfg.decision_features
            constants = Shield.from_dict(data["shield"]) if uses_constants else None
            self.shield = constants if self.cfg.shield else None
            self.actor = build_actor(self.cfg, int(data["obs_dim"]), gen, constants)
            self.decoder = build_decoder(self.cfg, int(data["obs_dim"]), self.ranges.m, gen)
            self.actor.load_state_dict(data["actor"])
            _load_acting_part(self.decoder, data["decoder"], TRAINING_ONLY)
            self.critic: torch.nn.Module | None = None
            if self.cfg.select_by_critic:
                codes = self.decoder.codes_np()
                self.critic = build_critic(self.cfg, int(data["obs_dim"]), gen, constants, codes)
                _load_acting_part(self.critic, data["critic"], CRITIC_TRAINING_ONLY)
                self.critic.eval()
        except (KeyError, TypeError, RuntimeError, ValueError) as e:
            raise CheckpointError(f"policy checkpoint ({str(path)!r}) is malformed: {e}") from e
        if scenario is not None and C.SCENARIO_SIZES[scenario][1:] != C.SCENARIO_SIZES[self.scenario][1:]:
            raise CheckpointError(
                f"policy checkpoint ({str(path)!r}) was trained on {self.scenario} (n, m = "
                f"{C.SCENARIO_SIZES[self.scenario][1:]}); it cannot act on {scenario} (n, m = {C.SCENARIO_SIZES[scenario][1:]})."
            )
        self.actor.eval()
        self.decoder.refresh_cache()
        self.visits: Visits | None = Visits() if self.cfg.shield_memory else None
        self.info = data.get("info", {})

    def reset(self, env: DroneChargerParallelEnv) -> None:
        """A new episode: the shield's memory (``shield_memory``) starts over; otherwise the policy is
        a function of the observation and the masks."""
        self.visits = Visits() if self.cfg.shield_memory else None

    @torch.no_grad()
    def joint_action(self, obs: np.ndarray, mask: np.ndarray | None) -> tuple[int, float]:
        latent = self.actor(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))[0].numpy()
        if self.critic is not None:
            codes = self.decoder.codes_np()
            latent = critic_choice(
                self.cfg, self.critic, codes, self.ranges, self.shield, latent, mask, obs, self.visits
            )
        return decode_action(self.cfg, self.decoder, self.ranges, self.shield, latent, mask, obs, self.visits)

    def act(self, observations: dict[str, np.ndarray], infos: dict[str, dict[str, Any]]) -> dict[str, Any]:
        a_dis, time = self.joint_action(observations[DRONE], joint_mask(infos, self.ranges.m))
        return joint_to_parallel(a_dis, time, self.ranges.m)


def slim_policy_file(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
    """Rewrite the policy file ``src`` as ``dst`` without the weights acting never uses: for files
    written before policy files left out the critic's Q2 (``save_policy`` now writes them so)."""
    data = load_checkpoint(src, (POLICY_KIND,))
    data["decoder"] = _acting_part(data["decoder"], TRAINING_ONLY)
    if "critic" in data:
        data["critic"] = _acting_part(data["critic"], CRITIC_TRAINING_ONLY)
    save_checkpoint(dst, POLICY_KIND, data)
