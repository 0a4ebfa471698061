"""HaDMC's shield (``hadmc.shield``): it removes only moves that no successful schedule makes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from baselines.common.seeding import make_generators
from baselines.common.time_map import TimeMap
from baselines.grd import grd_decision
from baselines.grd_ed import GRDEDPolicy
from baselines.optimal import solve
from drone_charger_marl import constants as C
from drone_charger_marl.env import CHARGER, DRONE
from drone_charger_marl.episodes import replay_stages, run_episode
from drone_charger_marl.errors import CheckpointError, ConfigError
from drone_charger_marl.joint import JointEnv
from drone_charger_marl.standard_set import load_deployments
from hadmc.agent import HaDMCAgent, refine_mask
from hadmc.config import HaDMCConfig, budget_config
from hadmc.policy import HaDMCPolicy
from hadmc.shield import MARGIN, Shield, Visits
from hadmc.trainer import train_hadmc

torch.set_num_threads(1)


def _shield(env: JointEnv) -> Shield:
    return Shield.from_params(env.m, env.parallel.deployments[0].params)


def test_max_observe_time_is_the_energy_left_after_the_cheapest_way_on() -> None:
    env = JointEnv(deployments=load_deployments("SA2", "test")[:1])
    obs, info = env.reset(seed=0)
    shield, sim = _shield(env), env.sim
    for _ in range(4):  # observe the first PoIs with tau_min, then check the numbers by hand
        nxt = sim.next_node()
        via = min(sim.t_drone[nxt][k] for k in range(sim.m))
        by_hand = (sim.energy - C.GAMMA_F * (sim.t_drone[sim.pos][nxt] + via)) / C.GAMMA_O
        assert shield.max_observe_time(obs) == pytest.approx(by_hand, abs=1e-4)
        assert shield.tau_min(obs) == pytest.approx(sim.tau_min[sim.done])
        obs, _, _, _, info = env.step((env.m, np.array([4.0], dtype=np.float32)))
    assert shield.max_observe_time(obs) < shield.tau_min(obs)  # 4 PoIs on: a dead end ahead
    assert shield.clamp_time(obs, env.m, 8.0) == shield.tau_min(obs)  # never below tau_min
    obs, info = env.reset(seed=0)
    assert 8.0 < shield.max_observe_time(obs)  # full battery: nothing to cap
    assert shield.clamp_time(obs, env.m, 8.0) == 8.0


def test_charging_is_raised_to_the_least_charge_that_lets_the_drone_move_on() -> None:
    env = JointEnv(deployments=load_deployments("SA1", "test")[:1])
    obs, info = env.reset(seed=0)
    shield, sim = _shield(env), env.sim
    assert shield.min_charge_time(obs, 0) == 0.0  # full battery at the depot: nothing to add
    while shield.refine(obs, info["action_mask"])[env.m :].any():  # observe until the shield says charge
        obs, _, _, _, info = env.step((env.m, np.array([4.0])))
    t, nxt = sim.t_drone, sim.next_node()
    for k in np.flatnonzero(info["action_mask"][: env.m]):
        arrival = sim.energy - C.GAMMA_F * t[sim.pos][k]
        onward = (
            C.GAMMA_F * (t[k][nxt] + min(t[nxt][j] for j in range(env.m))) + C.GAMMA_O * sim.tau_min[sim.done]
        )
        hop = C.GAMMA_F * min(t[k][j] for j in range(env.m) if j != k)
        by_hand = max(0.0, (min(onward, hop) - arrival) / C.GAMMA_C)
        assert shield.min_charge_time(obs, int(k)) == pytest.approx(by_hand, abs=1e-4)
        assert shield.clamp_time(obs, int(k), 0.0) == shield.min_charge_time(obs, int(k))
        assert shield.clamp_time(obs, int(k), 9.0) == max(9.0, shield.min_charge_time(obs, int(k)))
    k = int(np.flatnonzero(info["action_mask"][: env.m])[0])
    obs, _, _, _, info = env.step((k, np.array([shield.clamp_time(obs, k, 0.0)])))  # a 0 charge, raised
    assert sim.energy > 0 and (shield.refine(obs, info["action_mask"])[env.m :].any() or sum(
        info["action_mask"][j] for j in range(env.m) if j != k) > 0)  # fmt: skip


def test_shield_forbids_exactly_the_observations_that_strand_the_drone() -> None:
    """Observe for tau_min whenever the env's mask allows it: each move the shield forbade fails."""
    deployments = load_deployments("SA4", "train")[:20]
    env = JointEnv(deployments=deployments)
    shield = _shield(env)
    forbidden = 0
    for d in deployments:
        obs, info = env.reset(options={"deployment": d})
        while info["action_mask"][env.m :].any():
            mask = info["action_mask"]
            refined = shield.refine(obs, mask)
            assert refined is not None and refined.any() and np.all(refined <= mask)
            allowed = bool(refined[env.m :].any())
            obs, _, term, trunc, info = env.step((env.m, np.array([4.0])))
            assert (env.sim.failure == "stranded") == (not allowed), (d.id, env.sim.done)  # none is tight
            forbidden += not allowed
            if term or trunc:
                break
    assert forbidden >= 5
    assert shield.refine(obs, None) is None


@pytest.mark.parametrize("memory", [False, True])
@pytest.mark.parametrize("scenario", C.SCENARIOS)
def test_shield_keeps_every_move_of_the_optimal_schedule(scenario: str, memory: bool) -> None:
    """Lossless: the certified optimum's every stage is allowed and its tau is never capped; once all
    PoIs are observed, a stop on the way home (a tie) becomes the direct flight home, never slower."""
    deployments = load_deployments(scenario, "test")[:10]
    env = JointEnv(deployments=deployments)
    shield = _shield(env)
    for d in deployments:
        obs, info = env.reset(options={"deployment": d})
        optimum, visits = solve(d), Visits()
        for stage in optimum.schedule:
            (a, tau), (ck, tau_c) = stage[DRONE], stage[CHARGER]
            visited = visits.update(obs, env.m) if memory else None
            if env.sim.done == env.sim.n and a == 0 and info["action_mask"][env.m :].any():
                a = 1  # the shield's "home" part: fly home now instead
            a_dis = env.m * int(a) + int(ck)
            time = tau if a == 1 else tau_c
            assert shield.refine(obs, info["action_mask"], visited)[a_dis] == 1, (d.id, stage)
            if a == 0 or env.sim.done < env.sim.n:  # tau is not capped, tau~ not raised
                clamped = shield.clamp_time(obs, a_dis, time, visited)
                assert clamped == pytest.approx(time, abs=2 * MARGIN), (
                    d.id,
                    stage,
                )
            obs, _, term, trunc, info = env.step((a_dis, np.array([time], dtype=np.float64)))
            if term:
                break
        assert term and info["metrics"]["success"]
        assert info["metrics"]["objective"] >= optimum.objective * (1 - 1e-9), d.id


@pytest.mark.parametrize("memory", [False, True])
@pytest.mark.parametrize("scenario", ["SA1", "SA4", "SR4"])
def test_random_play_under_the_shield_never_fails(scenario: str, memory: bool) -> None:
    deployments = load_deployments(scenario, "train")[:20]
    env = JointEnv(deployments=deployments)
    shield = _shield(env)
    ranges = TimeMap.from_params(env.m, deployments[0].params)
    cfg = HaDMCConfig(mask_idle_rendezvous=True, shield=True, shield_memory=memory)
    rng = np.random.default_rng(0)
    outcomes = {"failed": 0, "success": 0, "truncated": 0}
    visits = Visits()
    for d in deployments:
        obs, info = env.reset(options={"deployment": d})
        while True:
            visited = visits.update(obs, env.m) if memory else None
            mask = refine_mask(cfg, env.m, shield, info["action_mask"], obs, visited)
            allowed = np.flatnonzero(mask)
            observe = allowed[allowed >= env.m]
            a_dis = int(rng.choice(observe if observe.size and rng.random() < 0.8 else allowed))
            u = rng.uniform(-1.0, 1.0)
            time = shield.clamp_time(obs, a_dis, ranges.to_time(a_dis, u), visited)
            obs, _, term, trunc, info = env.step((a_dis, np.array([time])))
            if term or trunc:
                outcomes["failed" if env.sim.failed else ("success" if term else "truncated")] += 1
                break
    assert outcomes["failed"] == 0, outcomes
    assert outcomes["success"] >= 15, outcomes


def test_shield_is_off_by_default_and_validated() -> None:
    assert HaDMCConfig().shield is False
    with pytest.raises(ConfigError, match="shield"):
        HaDMCConfig(shield=1)
    ranges = TimeMap(4, (4.0, 8.0), (0.0, 10.0))
    cfg = HaDMCConfig(hidden=(32, 32), decoder_hidden=(32, 32), shield=True)
    with pytest.raises(ConfigError, match="shield"):
        HaDMCAgent(cfg, 78, ranges, make_generators(0), torch.device("cpu"))


def test_a_shielded_policy_file_carries_its_shield(tmp_path) -> None:
    tiny = dict(
        pretrain_buffer_size=300, pretrain_steps=5, pretrain_batch_size=64, batch_size=32, total_steps=120,
        eval_every=120, checkpoint_every=120, eval_deployments=2, hidden=(16, 16), decoder_hidden=(16, 16),
    )  # fmt: skip
    result = train_hadmc("SA1", HaDMCConfig(shield=True, **tiny), 0, tmp_path, device="cpu", progress=False)
    policy = HaDMCPolicy(result.policy_path, "SA1")
    assert policy.shield == Shield.from_params(4, load_deployments("SA1", "train")[0].params)
    data = torch.load(result.policy_path, weights_only=True)
    del data["shield"]
    broken = tmp_path / "no_shield.pt"
    torch.save(data, broken)
    with pytest.raises(CheckpointError, match="malformed"):
        HaDMCPolicy(broken, "SA1")


def test_once_all_are_observed_the_shield_only_lets_the_drone_fly_home() -> None:
    deployments = load_deployments("SR1", "train")[:5]
    env = JointEnv(deployments=deployments)
    shield = _shield(env)
    for d in deployments:
        obs, info = env.reset(options={"deployment": d})
        while env.sim.done < env.sim.n:  # GRD up to the last PoI
            a, ck, full = grd_decision(env.sim)
            t = env.sim.tau_max[env.sim.done] if a == 1 else 10.0
            obs, _, _, _, info = env.step((env.m * a + ck, np.array([t])))
        mask = info["action_mask"]
        assert mask[env.m :].all() and mask[: env.m].any()  # the env allows both
        refined = shield.refine(obs, mask)
        assert not refined[: env.m].any() and np.array_equal(refined[env.m :], mask[env.m :])


def test_with_memory_the_shield_forbids_going_back_to_a_charging_point_before_the_next_poi() -> None:
    deployments = load_deployments("SA2", "train")[:1]
    env = JointEnv(deployments=deployments)
    shield, visits, m = _shield(env), Visits(), env.m
    obs, info = env.reset(seed=0)
    assert np.flatnonzero(visits.update(obs, m)).tolist() == [0]  # the drone starts at the depot
    for k in (3, 5):  # hop to c3, then to c5, charging a little at each, observing nothing
        obs, _, _, _, info = env.step((k, np.array([1.0])))
        visited = visits.update(obs, m)
        assert np.array_equal(visits.update(obs, m), visited)  # the same observation again: no change
    assert np.flatnonzero(visited).tolist() == [0, 3, 5]
    mask = info["action_mask"]
    refined = shield.refine(obs, mask, visited)
    assert mask[[0, 3]].all() and not refined[[0, 3, 5]].any()  # no way back, nor charging in place
    assert np.array_equal(refined[m:], shield.refine(obs, mask)[m:])
    # the least charge at c5 would hop back to c3; with the memory it must reach somewhere new
    assert shield.clamp_time(obs, 5, 0.0, visited) >= shield.clamp_time(obs, 5, 0.0)
    obs, _, _, _, info = env.step((m + 5, np.array([8.0])))  # observe p1: the memory starts over
    assert env.sim.done == 1 and not visits.update(obs, m).any()
    obs, _ = env.reset()
    assert np.flatnonzero(visits.update(obs, m)).tolist() == [0]  # a new episode: at the depot again
    with pytest.raises(ConfigError, match="shield_memory"):
        HaDMCConfig(shield_memory=True)


def test_a_policy_with_shield_memory_remembers_within_an_episode_only(tmp_path) -> None:
    tiny = dict(
        pretrain_buffer_size=300, pretrain_steps=5, pretrain_batch_size=64, batch_size=32, total_steps=120,
        eval_every=120, checkpoint_every=120, eval_deployments=2, hidden=(16, 16), decoder_hidden=(16, 16),
    )  # fmt: skip
    cfg = HaDMCConfig(shield=True, shield_memory=True, mask_idle_rendezvous=True, **tiny)
    result = train_hadmc("SA1", cfg, 0, tmp_path, device="cpu", progress=False)
    policy = HaDMCPolicy(result.policy_path, "SA1")
    d = load_deployments("SA1", "test")[0]
    first, again = run_episode(policy, d), run_episode(policy, d)
    assert first.stages == again.stages  # reset between episodes: the same deployment, the same play
    visited = policy.visits.visited
    assert visited is not None and visited.shape == (4,)
    replayed = replay_stages(d, first.stages)
    assert replayed["objective"] == first.metrics["objective"]


@pytest.mark.parametrize("scenario", ["SA1", "SA3", "SR4"])
def test_defer_charging_forbids_charging_exactly_while_grds_test_passes(scenario: str) -> None:
    """``defer_charging``: GRD-ED's every stage stays allowed (its route is GRD's), and a charge row
    is allowed only in states where GRD itself would go to charge."""
    deployments = load_deployments(scenario, "test")[:5]
    env = JointEnv(deployments=deployments)
    shield = _shield(env)
    cfg = HaDMCConfig(shield=True, defer_charging=True)
    forbidden = 0
    for d in deployments:
        record = run_episode(GRDEDPolicy(), d)
        obs, info = env.reset(options={"deployment": d})
        for stage in record.stages:
            (a, tau), (ck, tau_c) = stage[DRONE], stage[CHARGER]
            mask = refine_mask(cfg, env.m, shield, info["action_mask"], obs)
            assert mask[env.m * int(a) + int(ck)] == 1, (d.id, stage)
            grd_observes = grd_decision(env.sim)[0] == 1
            if env.sim.done < env.sim.n and grd_observes:
                assert not mask[: env.m].any(), (d.id, stage)
                forbidden += 1
            obs, _, term, _, info = env.step((env.m * int(a) + int(ck), np.array([tau if a else tau_c])))
            if term:
                break
        assert info["metrics"]["success"]
    assert forbidden > 0
    with pytest.raises(ConfigError, match="defer_charging"):
        HaDMCConfig(defer_charging=True)


def test_full_observation_and_full_charge_fix_the_times(tmp_path) -> None:
    """A policy trained with ``full_observation`` (and ``defer_charging``, ``full_charge``) observes
    each PoI for its tau_max, or for the survivable time where that is less, and charges to a full
    battery; without it the decoded taus vary."""
    cfg = budget_config(
        "smoke", 600, shield=True, defer_charging=True, full_observation=True, full_charge=True
    )
    policy = HaDMCPolicy(train_hadmc("SR1", cfg, 0, tmp_path / "run", progress=False).policy_path)
    deployments = load_deployments("SR1", "test")[:3]
    env = JointEnv(deployments=deployments)
    shield, observed, charged = _shield(env), 0, 0
    for d in deployments:
        stages = run_episode(policy, d).stages
        obs, info = env.reset(options={"deployment": d})
        for stage in stages:
            (a, tau), (ck, tau_c) = stage[DRONE], stage[CHARGER]
            if a == 1 and env.sim.done < env.sim.n:
                expected = min(env.sim.tau_max[env.sim.done], shield.max_observe_time(obs) - MARGIN)
                assert tau == pytest.approx(max(expected, env.sim.tau_min[env.sim.done])), (d.id, stage)
                observed += 1
            elif a == 0:
                arrival = env.sim.energy - C.GAMMA_F * env.sim.t_drone[env.sim.pos][ck]
                assert tau_c == pytest.approx((env.sim.capacity - arrival) / C.GAMMA_C), (d.id, stage)
                charged += 1
            obs, _, term, _, info = env.step((env.m * int(a) + int(ck), np.array([tau if a else tau_c])))
            if term:
                break
    assert observed > 0 and charged > 0
    plain = HaDMCPolicy(
        train_hadmc(
            "SR1",
            dataclasses.replace(cfg, full_observation=False, full_charge=False),
            0,
            tmp_path / "plain",
            progress=False,
        ).policy_path
    )
    taus = [s[DRONE][1] for d in deployments for s in run_episode(plain, d).stages if s[DRONE][0] == 1]
    assert len(set(np.round(taus, 6))) > 3
