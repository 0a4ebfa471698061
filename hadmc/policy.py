"""A trained HaDMC model as a leaderboard ``Policy`` on the two-agent ParallelEnv.

The policy file holds only what acting needs (actor, decoder with its latent bounds, the
config and the scenario's sizes), a few hundred kB, so reference checkpoints can ship with the
package. It acts from observations and the env's masks only.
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
from drone_charger_marl.errors import CheckpointError
from drone_charger_marl.joint import joint_mask
from hadmc.agent import build_actor, build_decoder, decode_action
from hadmc.config import HaDMCConfig

POLICY_KIND = "hadmc-policy"
TRAINING_ONLY = ("aae.encoder.", "aae.discriminator.")
"""Decoder weights that acting never uses (a_con = decoder(x)); left out of policy files."""


def save_policy(
    path: str | os.PathLike[str],
    cfg: HaDMCConfig,
    scenario: str,
    obs_dim: int,
    ranges: TimeMap,
    actor: torch.nn.Module,
    decoder: torch.nn.Module,
    info: dict[str, Any],
) -> None:
    save_checkpoint(
        path,
        POLICY_KIND,
        {
            "config": cfg.to_dict(),
            "scenario": scenario,
            "obs_dim": obs_dim,
            "ranges": {"m": ranges.m, "observe": list(ranges.observe), "charge": list(ranges.charge)},
            "actor": {k: v.cpu() for k, v in actor.state_dict().items()},
            "decoder": {
                k: v.cpu() for k, v in decoder.state_dict().items() if not k.startswith(TRAINING_ONLY)
            },
            "info": info,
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
            self.actor = build_actor(self.cfg, int(data["obs_dim"]), gen)
            self.decoder = build_decoder(self.cfg, int(data["obs_dim"]), self.ranges.m, gen)
            self.actor.load_state_dict(data["actor"])
            missing, unexpected = self.decoder.load_state_dict(data["decoder"], strict=False)
            if unexpected or any(not k.startswith(TRAINING_ONLY) for k in missing):
                raise KeyError(f"decoder weights missing {missing} or unexpected {unexpected}")
        except (KeyError, TypeError, RuntimeError, ValueError) as e:
            raise CheckpointError(f"policy checkpoint ({str(path)!r}) is malformed: {e}") from e
        if scenario is not None and C.SCENARIO_SIZES[scenario][1:] != C.SCENARIO_SIZES[self.scenario][1:]:
            raise CheckpointError(
                f"policy checkpoint ({str(path)!r}) was trained on {self.scenario} (n, m = "
                f"{C.SCENARIO_SIZES[self.scenario][1:]}); it cannot act on {scenario} (n, m = {C.SCENARIO_SIZES[scenario][1:]})."
            )
        self.actor.eval()
        self.decoder.refresh_cache()
        self.info = data.get("info", {})

    def reset(self, env: DroneChargerParallelEnv) -> None:
        """Nothing to reset: the policy is a function of the observation and the masks."""

    @torch.inference_mode()
    def joint_action(self, obs: np.ndarray, mask: np.ndarray | None) -> tuple[int, float]:
        latent = self.actor(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))[0].numpy()
        return decode_action(self.cfg, self.decoder, self.ranges, latent, mask)

    def act(self, observations: dict[str, np.ndarray], infos: dict[str, dict[str, Any]]) -> dict[str, Any]:
        a_dis, time = self.joint_action(observations[DRONE], joint_mask(infos, self.ranges.m))
        return joint_to_parallel(a_dis, time, self.ranges.m)
