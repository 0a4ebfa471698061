"""Property tests: any valid action keeps the state sane; malformed actions raise clearly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import drone_charger_marl as dcm
from drone_charger_marl.errors import InvalidActionError, InvalidActionTypeError

ENVS = {s: dcm.parallel_env(scenario=s, split="test") for s in ("SA1", "SR2", "SA4")}

stage = st.tuples(
    st.integers(0, 1),
    st.floats(-50, 50, allow_nan=False),
    st.integers(0, 15),
    st.floats(-50, 50, allow_nan=False),
    st.booleans(),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    scenario=st.sampled_from(sorted(ENVS)), seed=st.integers(0, 10_000), stages=st.lists(stage, max_size=60)
)
def test_valid_actions_keep_invariants(scenario, seed, stages):
    env = ENVS[scenario]
    obs, infos = env.reset(seed=seed)
    sim = env.sim
    last_td, last_tc = 0.0, 0.0
    for a, tau, ck, tau_c, follow_mask in stages:
        if not env.agents:
            break
        ck = ck % env.m
        if follow_mask:
            dmask, cmask = infos["drone_0"]["action_mask"], infos["charger_0"]["action_mask"]
            a = a if dmask[a] else 1 - a
            if cmask.any() and not cmask[ck]:
                ck = int(np.flatnonzero(cmask)[0])
        obs, rewards, terms, truncs, infos = env.step(
            {"drone_0": (a, np.array([tau], np.float32)), "charger_0": (ck, np.array([tau_c], np.float32))}
        )
        assert -1e-9 <= sim.energy <= sim.capacity + 1e-9
        assert sim.t_d >= last_td and sim.t_c >= last_tc
        last_td, last_tc = sim.t_d, sim.t_c
        assert -1e-12 <= sim.utility <= 1.0 + 1e-12
        assert np.isfinite(rewards["drone_0"]) and rewards["drone_0"] == rewards["charger_0"]
        assert env.observation_space("drone_0").contains(obs["drone_0"])
        if terms["drone_0"] or truncs["drone_0"]:
            m = infos["drone_0"]["metrics"]
            assert m["objective"] >= 0.0
            split = m["flight_time"] + m["observing_time"] + m["charging_time"] + m["waiting_time"]
            assert split == pytest.approx(m["total_time"], rel=1e-9, abs=1e-9)


BAD_CONTINUOUS = [
    np.array([np.nan], np.float32),
    np.array([np.inf]),
    float("-inf"),
    np.zeros(2),
    np.zeros((1, 1)),
]
BAD_TYPES = ["7", None, object(), {"tau": 1}, np.array(["x"])]


def _ok():
    return {"drone_0": (1, np.array([6.0], np.float32)), "charger_0": (0, np.array([0.0], np.float32))}


@pytest.mark.parametrize("bad", BAD_CONTINUOUS)
@pytest.mark.parametrize("agent", ["drone_0", "charger_0"])
def test_malformed_continuous_raises_value_error(agent, bad):
    env = ENVS["SA1"]
    env.reset(seed=0)
    actions = _ok()
    actions[agent] = (actions[agent][0], bad)
    with pytest.raises(InvalidActionError, match=agent):
        env.step(actions)


@pytest.mark.parametrize("bad", BAD_TYPES)
@pytest.mark.parametrize("agent", ["drone_0", "charger_0"])
def test_wrong_continuous_type_raises_type_error(agent, bad):
    env = ENVS["SA1"]
    env.reset(seed=0)
    actions = _ok()
    actions[agent] = (actions[agent][0], bad)
    with pytest.raises((InvalidActionTypeError, InvalidActionError), match=agent):
        env.step(actions)


@pytest.mark.parametrize(
    ("action", "error"),
    [
        ((2, np.array([6.0])), InvalidActionError),
        ((-1, np.array([6.0])), InvalidActionError),
        ((1.0, np.array([6.0])), InvalidActionTypeError),
        ((True, np.array([6.0])), InvalidActionTypeError),
        ((1, np.array([6.0]), 3), InvalidActionError),
        ("observe", InvalidActionTypeError),
        (None, InvalidActionTypeError),
    ],
)
def test_malformed_discrete_or_shape_raises(action, error):
    env = ENVS["SA1"]
    env.reset(seed=0)
    actions = _ok()
    actions["drone_0"] = action
    with pytest.raises(error, match="drone_0"):
        env.step(actions)
    assert isinstance(error("x"), (ValueError, TypeError))


def test_missing_agent_raises():
    env = ENVS["SA1"]
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match="charger_0"):
        env.step({"drone_0": (1, np.array([6.0]))})


def test_malformed_action_leaves_state_unchanged():
    env = ENVS["SA1"]
    env.reset(seed=0)
    before = env.state()
    with pytest.raises(InvalidActionError):
        env.step({"drone_0": (1, np.array([np.nan])), "charger_0": (0, np.array([0.0]))})
    assert np.array_equal(env.state(), before) and env.sim.stage == 0


def test_same_seed_same_deployment_and_trajectory():
    def rollout(seed):
        env = dcm.parallel_env(scenario="SR2", split="train")
        obs, infos = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        trace = [obs["drone_0"].copy()]
        while env.agents:
            act = {
                "drone_0": (int(rng.integers(2)), np.array([rng.uniform(4, 8)], np.float32)),
                "charger_0": (int(rng.integers(env.m)), np.array([rng.uniform(0, 10)], np.float32)),
            }
            obs, r, *_, infos = env.step(act)
            trace.append((obs["drone_0"].copy(), r["drone_0"]))
        return env.deployment.id, trace, infos["drone_0"]["metrics"]

    a, b, c = rollout(5), rollout(5), rollout(6)
    assert a[0] == b[0] and a[2] == b[2]
    assert all(np.array_equal(x[0], y[0]) and x[1] == y[1] for x, y in zip(a[1][1:], b[1][1:]))
    assert (a[0], a[2]) != (c[0], c[2])
