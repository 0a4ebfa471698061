"""The decision features (hadmc.features): values against the simulator, and the option end to end."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from baselines.common.seeding import make_generators
from baselines.common.time_map import TimeMap
from baselines.grd import grd_decision, grd_stage
from baselines.grd_ed import early_dispatch_decision
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import JointEnv, stage_as_joint
from drone_charger_marl.standard_set import load_deployments
from hadmc.agent import HaDMCAgent
from hadmc.config import HaDMCConfig
from hadmc.features import DecisionFeatures, feature_size
from hadmc.policy import HaDMCPolicy
from hadmc.shield import Shield
from hadmc.trainer import train_hadmc


def _expected(sim) -> np.ndarray:
    """The features by hand from the simulator's own travel times and state."""
    m, n, cap = sim.m, sim.n, sim.capacity
    td, nxt = np.array(sim.t_drone), sim.next_node()
    after = (m + sim.done + 1 if sim.done + 1 < n else 0) if sim.done < n else nxt
    tau_max = sim.tau_max[sim.done] if sim.done < n else 0.0
    full_charge = cap / sim.gamma_c
    to_cp, cp_to_target = td[sim.pos, :m] / cap, td[:m, nxt] / cap
    charger = np.array(sim.t_charger)[sim.cp, :m] / full_charge
    spare = (sim.energy - td[sim.pos, nxt] - tau_max) / cap - cp_to_target.min()
    lead = max(0.0, sim.t_c - sim.t_d) / full_charge
    target = [td[sim.pos, nxt] / cap, cp_to_target.min(), spare, td[nxt, after] / cap, lead]
    return np.concatenate([to_cp, cp_to_target, charger, sim.energy / cap - to_cp, target])


@pytest.mark.parametrize("scenario", ["SA1", "SR3"])
def test_features_are_the_travel_energies_and_times_of_the_stage(scenario: str) -> None:
    deps = load_deployments(scenario, "train")[:2]
    env = JointEnv(deployments=deps)
    shield = Shield.from_params(env.m, deps[0].params)
    obs, _ = env.reset(seed=0)
    features = DecisionFeatures(obs.shape[0], env.m, shield.area_size, shield.capacity, shield.tau_scale)
    stages, leads = 0, 0
    for _ in range(2):  # two GRD episodes, on both deployments
        while True:
            sim = env.sim
            out = features(torch.as_tensor(obs).unsqueeze(0))[0].double().numpy()
            assert out.shape == (obs.shape[0] + feature_size(env.m),)
            assert np.array_equal(out[: obs.shape[0]], obs)  # the raw observation is kept
            np.testing.assert_allclose(out[obs.shape[0] :], _expected(sim), atol=5e-6)
            leads += sim.t_c > sim.t_d
            a, ck, full = grd_decision(sim)
            if a == 1:
                t = sim.tau_max[sim.done] if sim.done < sim.n else 0.0
            else:
                t = (sim.capacity - max(sim.energy - sim.t_drone[sim.pos][ck], 0.0)) / sim.gamma_c
            obs, _, term, trunc, info = env.step((env.m * a + ck, np.array([t], np.float32)))
            stages += 1
            if term or trunc:
                assert info["metrics"]["success"]
                obs, _ = env.reset()
                break
    assert stages > 20


def test_decision_features_are_off_by_default_validated_and_need_the_constants() -> None:
    assert HaDMCConfig().decision_features is False
    with pytest.raises(ConfigError, match="decision_features"):
        HaDMCConfig(decision_features=1)
    cfg = HaDMCConfig(hidden=(32, 32), decoder_hidden=(32, 32), decision_features=True)
    with pytest.raises(ConfigError, match="decision_features"):
        HaDMCAgent(cfg, 78, TimeMap(4, (4.0, 8.0), (0.0, 10.0)), make_generators(0), torch.device("cpu"))


def test_a_policy_file_with_decision_features_rebuilds_the_featured_actor(tmp_path) -> None:
    tiny = dict(
        pretrain_buffer_size=300, pretrain_steps=5, pretrain_batch_size=64, batch_size=32, total_steps=120,
        eval_every=120, checkpoint_every=120, eval_deployments=2, hidden=(16, 16), decoder_hidden=(16, 16),
    )  # fmt: skip
    cfg = HaDMCConfig(decision_features=True, **tiny)
    result = train_hadmc("SA1", cfg, 0, tmp_path, device="cpu", progress=False)
    policy = HaDMCPolicy(result.policy_path, "SA1")
    assert isinstance(policy.actor.features, DecisionFeatures) and policy.shield is None
    data = torch.load(result.policy_path, weights_only=True)
    env = JointEnv(deployments=load_deployments("SA1", "test")[:1])
    obs, info = env.reset(seed=0)
    a_dis, time = policy.joint_action(obs, info["action_mask"])
    assert 0 <= a_dis < 2 * env.m and np.isfinite(time)
    in_dim = data["actor"]["trunk.0.weight"].shape[1]
    assert in_dim == obs.shape[0] + feature_size(env.m)


@pytest.mark.parametrize("scenario", ["SA1", "SR1", "SA4", "SR4"])
def test_lookahead_points_where_grd_ed_sends_the_charger(scenario: str) -> None:
    """Along GRD-ED's episodes, whenever it observes, the look-ahead one-hot is the charging point it
    sends the charger to (all zero exactly when the charger stays), and the count is the PoIs it
    observes before that charge."""
    deps = load_deployments(scenario, "test")[:10]
    env = JointEnv(deployments=deps)
    shield = Shield.from_params(env.m, deps[0].params)
    assert HaDMCConfig().lookahead_features is False
    with pytest.raises(ConfigError, match="lookahead_features"):
        HaDMCConfig(lookahead_features=True)
    observing = 0
    for d in deps:
        obs, _ = env.reset(options={"deployment": d})
        features = DecisionFeatures(
            obs.shape[0], env.m, shield.area_size, shield.capacity, shield.tau_scale, lookahead=True
        )
        assert features.out_dim == obs.shape[0] + feature_size(env.m, lookahead=True)
        while not env.sim.finished:
            decision = early_dispatch_decision(env.sim)
            if decision is None:  # GRD gives up (SR1 has such deployments)
                break
            a, tau, ck, tau_c = grd_stage(env.sim, decision)
            out = features(torch.as_tensor(obs).unsqueeze(0))[0, -(env.m + 1) :].numpy()
            if a == 1 and env.sim.done < env.sim.n:
                observing += 1
                onehot, before = out[: env.m], out[-1] * env.sim.n
                ahead = copy.deepcopy(env.sim)
                while (step := grd_decision(ahead)) is not None and step[0] == 1 and not ahead.finished:
                    ahead.step(*grd_stage(ahead, step))
                if step is not None and step[0] == 0:  # GRD charges ahead: there, after that many PoIs
                    assert onehot.argmax() == ck and onehot.sum() == 1.0, d.id
                    assert before == pytest.approx(ahead.done - env.sim.done, abs=1e-4)
                else:
                    assert onehot.sum() == 0.0 and ck == env.sim.cp
            a_dis, time = stage_as_joint(a, tau, ck, tau_c, env.m)
            obs, *_ = env.step((a_dis, np.array([time], np.float32)))
    assert observing >= 9 * env.sim.n  # (nearly) every PoI of the 10 deployments was checked
