"""The grd_charge_point option: the drone charges where GRD would, read from the observation."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.grd import grd_decision, grd_stage
from drone_charger_marl.episodes import replay_stages, run_episode
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import JointEnv, stage_as_joint
from drone_charger_marl.standard_set import load_deployments
from hadmc.agent import refine_mask
from hadmc.config import HaDMCConfig, budget_config
from hadmc.policy import HaDMCPolicy
from hadmc.shield import Shield, Visits
from hadmc.trainer import train_hadmc

DEFER = {"shield": True, "shield_memory": True, "defer_charging": True}


@pytest.mark.parametrize("scenario", ["SA2", "SR4"])
def test_along_grds_episodes_its_point_is_the_only_charge_row_and_its_moves_stay_allowed(scenario) -> None:
    deps = load_deployments(scenario, "test")[:5]
    with_point, without = HaDMCConfig(**DEFER, grd_charge_point=True), HaDMCConfig(**DEFER)
    env = JointEnv(deployments=deps)
    m, shield = env.m, Shield.from_params(env.m, deps[0].params)
    charges = wider = 0
    for d in deps:
        obs, info = env.reset(options={"deployment": d})
        visits = Visits()
        while not env.sim.finished and (decision := grd_decision(env.sim)) is not None:
            a, tau, ck, tau_c = grd_stage(env.sim, decision)
            a_dis, time = stage_as_joint(a, tau, ck, tau_c, m)
            visited = visits.update(obs, m)
            mask = refine_mask(with_point, m, shield, info["action_mask"], obs, visited)
            assert mask[a_dis], (d.id, env.sim.done, a, ck)  # GRD's schedule is kept
            if a == 0:
                assert np.flatnonzero(mask[:m]).tolist() == [ck]
                charges += 1
                base = refine_mask(without, m, shield, info["action_mask"], obs, visited)
                wider += int(base[:m].sum()) > 1
            obs, _, _, _, info = env.step((a_dis, np.array([time], np.float32)))
        assert env.sim.success
    # without the option the shield leaves a choice of charging point at many of these stages
    assert charges >= 5 * 3 and wider >= charges // 3


def test_grd_charge_point_needs_defer_charging() -> None:
    with pytest.raises(ConfigError, match=r"grd_charge_point \(True\) needs defer_charging \(False\)"):
        HaDMCConfig(shield=True, grd_charge_point=True)
    assert HaDMCConfig(**DEFER, grd_charge_point=True).grd_charge_point


def test_a_run_with_the_option_trains_and_its_policy_file_replays_with_it(tmp_path) -> None:
    recipe = {**DEFER, "decision_features": True, "canonical_order": True, "table_code": "circle"}
    cfg = budget_config(
        "smoke", 400, **recipe, full_observation=True, full_charge=True, grd_charge_point=True
    )
    policy = HaDMCPolicy(train_hadmc("SR1", cfg, 0, tmp_path / "run", progress=False).policy_path)
    assert policy.cfg.grd_charge_point
    for d in load_deployments("SR1", "test")[:2]:
        episode = run_episode(policy, d)
        assert episode.stages and replay_stages(d, episode.stages) == episode.metrics
