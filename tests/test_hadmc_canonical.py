"""The canonical_order option: charging points ranked clockwise (or by the drone's detour, per
state), read from the observation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines.common.seeding import make_generators
from baselines.common.time_map import TimeMap
from baselines.grd import grd_stage
from baselines.grd_ed import early_dispatch_decision
from drone_charger_marl.deployment import clockwise_angle
from drone_charger_marl.episodes import replay_stages, run_episode
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import JointEnv, stage_as_joint
from drone_charger_marl.standard_set import load_deployments
from hadmc.agent import HaDMCAgent, decode_action, refine_mask, table_env_rows
from hadmc.canonical import env_rows, permute_obs, point_ranks
from hadmc.config import HaDMCConfig, budget_config
from hadmc.features import DecisionFeatures
from hadmc.policy import HaDMCPolicy
from hadmc.shield import Shield
from hadmc.trainer import train_hadmc


def _observations(scenario: str, count: int = 5) -> tuple[list, np.ndarray]:
    deps = load_deployments(scenario, "test")[:count]
    env = JointEnv(deployments=deps)
    return deps, np.stack([env.reset(options={"deployment": d})[0] for d in deps])


@pytest.mark.parametrize("scenario", ["SA1", "SR4"])
def test_ranks_are_the_clockwise_order_around_the_depot_read_from_the_observation(scenario: str) -> None:
    deps, obs = _observations(scenario)
    ranks = point_ranks(torch.as_tensor(obs), deps[0].m).numpy()
    for d, o, r in zip(deps, obs, ranks):
        centre = tuple(d.cp_xy[0])
        expected = [0] + sorted(range(1, d.m), key=lambda k: clockwise_angle(*d.cp_xy[k], centre))
        assert r.tolist() == expected
        rows = env_rows(o, d.m)
        assert sorted(rows.tolist()) == list(range(2 * d.m))  # a relabelling of the joint actions
        assert rows.tolist() == expected + [d.m + k for k in expected]


@pytest.mark.parametrize("scenario", ["SA2", "SR4"])
def test_detour_ranks_order_the_points_by_the_drones_flight_through_them_to_its_next_target(
    scenario: str,
) -> None:
    deps, obs = _observations(scenario)
    rng = np.random.default_rng(0)
    for d, o in zip(deps, obs):
        area = d.params.area_size
        for i in range(4):  # the drone at the depot (reset), then at PoI i - 1 heading for PoI i
            if i:
                o = o.copy()
                o[0:2], o[5:7] = d.poi_xy[i - 1] / area, d.poi_xy[i] / area
            here, target = o[0:2] * area, o[5:7] * area
            flight = [np.linalg.norm(c - here) + np.linalg.norm(c - target) for c in d.cp_xy]
            expected = np.argsort(flight, kind="stable").tolist()
            assert point_ranks(torch.as_tensor(o[None]), d.m, "detour")[0].tolist() == expected
            assert env_rows(o, d.m, "detour").tolist() == expected + [d.m + k for k in expected]
        assert expected != sorted(expected)  # not the env's order
    mixed = obs.copy()
    mixed[:, 0:2] = rng.uniform(0.0, 1.0, size=(len(obs), 2))  # a batch ranks row by row
    batch = point_ranks(torch.as_tensor(mixed), deps[0].m, "detour")
    for row, o in zip(batch, mixed):
        assert torch.equal(row, point_ranks(torch.as_tensor(o[None]), deps[0].m, "detour")[0])


def test_grd_ranks_put_the_anchor_first_and_the_rest_by_detour() -> None:
    deps, obs = _observations("SR3", 3)
    m = deps[0].m
    detour = point_ranks(torch.as_tensor(obs), m, "detour")
    anchor = torch.tensor([-1, 5, int(detour[2, 0])])
    ranks = point_ranks(torch.as_tensor(obs), m, "grd", anchor)
    assert torch.equal(ranks[0], detour[0]) and torch.equal(ranks[2], detour[2])
    assert ranks[1].tolist() == [5] + [k for k in detour[1].tolist() if k != 5]
    with pytest.raises(ConfigError, match="anchor"):
        point_ranks(torch.as_tensor(obs), m, "grd")


@pytest.mark.parametrize("scenario", ["SA4", "SR2"])
def test_grd_key_rank_0_is_grd_eds_joint_action_whenever_it_moves_the_charger(scenario: str) -> None:
    """Along GRD-ED's episodes: when it charges, row "charge, rank 0" is its action; when it
    observes and sends the charger ahead, row "observe, rank 0" is."""
    deps = load_deployments(scenario, "test")[:5]
    cfg = HaDMCConfig(
        shield=True,
        decision_features=True,
        lookahead_features=True,
        canonical_order=True,
        canonical_key="grd",
    )
    env = JointEnv(deployments=deps)
    shield = Shield.from_params(env.m, deps[0].params)
    m, checked = env.m, {0: 0, 1: 0}
    for d in deps:
        obs, _ = env.reset(options={"deployment": d})
        while not env.sim.finished and (decision := early_dispatch_decision(env.sim)) is not None:
            a, tau, ck, tau_c = grd_stage(env.sim, decision)
            a_dis, time = stage_as_joint(a, tau, ck, tau_c, m)
            rows = table_env_rows(cfg, m, shield, obs)
            if a == 0 or (ck != env.sim.cp and env.sim.done < env.sim.n):
                assert rows[m * a] == a_dis, (d.id, env.sim.done, a, ck)
                checked[a] += 1
            obs, *_ = env.step((a_dis, np.array([time], np.float32)))
    assert checked[0] >= 5 * 5 and checked[1] >= 5 * 3  # charges and dispatches seen on every deployment


def test_anchor_start_acts_at_rank_0_before_it_learns() -> None:
    """Along GRD-ED's episodes, the first policy's action is rank 0 of its half (observe or charge:
    the grd key's anchor) wherever the refined mask allows that row; Kaiming's often is not."""
    options = {"canonical_key": "grd", "lookahead_features": True, "defer_charging": True}
    agent, deps = _agent("SR3", anchor_start=True, **options)
    other, _ = _agent("SR3", **options)
    assert torch.count_nonzero(agent.td3.actor.z_head.weight[1:]) == 0
    assert torch.count_nonzero(other.td3.actor.z_head.weight[1:]) > 0
    env, m, checked, other_at_0 = JointEnv(deployments=deps), agent.ranges.m, 0, 0
    for d in deps:
        obs, info = env.reset(options={"deployment": d})
        while not env.sim.finished and (decision := early_dispatch_decision(env.sim)) is not None:
            rows = table_env_rows(agent.cfg, m, agent.shield, obs)
            mask = refine_mask(agent.cfg, m, agent.shield, info["action_mask"], obs)
            for learner in (agent, other):
                a_dis = learner.greedy(obs, info["action_mask"])[0]
                anchor = rows[m * (a_dis // m)]  # rank 0 of the chosen half
                if mask[anchor] and learner is agent:
                    assert a_dis == anchor
                    checked += 1
                elif mask[anchor]:
                    other_at_0 += a_dis == anchor
            a_dis, time = stage_as_joint(*grd_stage(env.sim, decision), m)
            obs, _, _, _, info = env.step((a_dis, np.array([time], np.float32)))
    assert checked >= 50 and other_at_0 < checked / 2


def test_features_see_the_charging_points_in_rank_order() -> None:
    deps, obs = _observations("SA4")
    shield = Shield.from_params(deps[0].m, deps[0].params)
    args = (obs.shape[1], deps[0].m, shield.area_size, shield.capacity, shield.tau_scale, True)
    raw = torch.as_tensor(obs)
    ordered = permute_obs(raw, deps[0].m)
    assert not torch.equal(ordered, raw) and torch.equal(ordered.sort(dim=1).values, raw.sort(dim=1).values)
    assert torch.allclose(DecisionFeatures(*args, canonical=True)(raw), DecisionFeatures(*args)(ordered))
    by_detour = permute_obs(raw, deps[0].m, "detour")
    assert not torch.equal(by_detour, ordered)
    assert torch.allclose(
        DecisionFeatures(*args, canonical=True, canonical_key="detour")(raw),
        DecisionFeatures(*args)(by_detour),
    )


def _agent(scenario: str, **options) -> tuple[HaDMCAgent, list]:
    deps = load_deployments(scenario, "test")[:3]
    cfg = HaDMCConfig(
        shield=True, decision_features=True, canonical_order=True, table_code="circle", **options
    )
    env = JointEnv(deployments=deps)
    ranges = TimeMap.from_params(env.m, deps[0].params)
    shield = Shield.from_params(env.m, deps[0].params)
    return HaDMCAgent(
        cfg, env.observation_space.shape[0], ranges, make_generators(0), torch.device("cpu"), shield
    ), deps


@pytest.mark.parametrize("key", ["angle", "detour", "grd"])
def test_a_row_in_rank_order_decodes_to_its_env_action_and_exploration_stores_it(key: str) -> None:
    agent, deps = _agent(
        "SR2", random_action_prob=1.0, exploration_noise=0.0, canonical_key=key, lookahead_features=True
    )
    m, codes = agent.ranges.m, agent.decoder.codes_np()
    env = JointEnv(deployments=deps)
    obs, info = env.reset(options={"deployment": deps[0]})
    rows = table_env_rows(agent.cfg, m, agent.shield, obs)
    if key != "grd":
        assert rows.tolist() == env_rows(obs, m, key).tolist()
    x = np.zeros(agent.cfg.x_dim)
    for row in range(2 * m):
        latent = np.concatenate([codes[row], x])
        a_dis, _ = decode_action(agent.cfg, agent.decoder, agent.ranges, agent.shield, latent, None, obs)
        assert a_dis == rows[row]
    seen = set()
    for _ in range(200):  # random joint actions: the stored latent is that action's row
        (a_dis, _), latent = agent.explore(obs, info["action_mask"])
        row = int(np.argmin(((codes - latent[: agent.cfg.kappa1]) ** 2).sum(1)))
        assert rows[row] == a_dis
        seen.add(a_dis)
    assert len(seen) > 1


def test_canonical_order_needs_decision_features_and_no_demonstrations() -> None:
    with pytest.raises(ConfigError, match="canonical_order .* needs decision_features"):
        HaDMCConfig(canonical_order=True)
    with pytest.raises(ConfigError, match="canonical_order .* demonstrations"):
        HaDMCConfig(canonical_order=True, decision_features=True, demonstrations="GRD-ED")
    with pytest.raises(ConfigError, match="canonical_key \\('nearest'\\) must be one of"):
        HaDMCConfig(canonical_order=True, decision_features=True, canonical_key="nearest")
    with pytest.raises(ConfigError, match="anchor_start .* needs table_code 'circle'"):
        HaDMCConfig(anchor_start=True)
    with pytest.raises(ConfigError, match="canonical_key \\('grd'\\) needs lookahead_features"):
        HaDMCConfig(shield=True, decision_features=True, canonical_order=True, canonical_key="grd")
    with pytest.raises(ConfigError, match="canonical_key \\('grd'\\) needs shield"):
        HaDMCConfig(
            decision_features=True, lookahead_features=True, canonical_order=True, canonical_key="grd"
        )
    with pytest.raises(ConfigError, match="canonical_key \\('detour'\\) needs canonical_order"):
        HaDMCConfig(decision_features=True, canonical_key="detour")


def test_a_canonical_run_trains_and_its_policy_file_replays(tmp_path) -> None:
    cfg = budget_config(
        "smoke", 600, shield=True, decision_features=True, canonical_order=True, table_code="circle"
    )
    result = train_hadmc("SR1", cfg, 0, tmp_path / "run", progress=False)
    policy = HaDMCPolicy(result.policy_path)
    for d in load_deployments("SR1", "test")[:3]:
        episode = run_episode(policy, d)
        assert episode.stages and replay_stages(d, episode.stages) == episode.metrics
