"""The env options any learner may use (issue 32, item 5): ``reward="rate"`` (utility gained minus
rho x time, Dinkelbach's parametric form) and ``observation="relative"`` (physical quantities seen
from the drone), through every front end; the training record a policy carries of them."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test
from test_vector import assert_infos_equal, assert_values_equal, joint_actions

import drone_charger_marl as dcm
from baselines.grd import GRDPolicy
from drone_charger_marl import protocol
from drone_charger_marl.env import CHARGER, DRONE, DroneChargerParallelEnv
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import JointEnv
from drone_charger_marl.observation import observation_size, spec_size
from drone_charger_marl.options import env_options, policy_observation, training_record
from drone_charger_marl.reward import RewardConfig, stage_reward
from drone_charger_marl.standard_set import load_deployments
from drone_charger_marl.vector import JointDiscreteVectorEnv, JointVectorEnv, ParallelVectorEnv


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        yield


def play_grd(env: DroneChargerParallelEnv, d, rates=()) -> tuple[float, dict]:
    """GRD's episode on ``d`` (``rates[k]`` set before stage k where given): (return, metrics)."""
    obs, infos = env.reset(options={"deployment": d})
    policy = GRDPolicy()
    policy.reset(env)
    total, k = 0.0, 0
    while env.agents:
        if k < len(rates):
            env.set_rate(rates[k])
        obs, rewards, _, _, infos = env.step(policy.act(obs, infos))
        total += rewards[DRONE]
        k += 1
    return total, infos[DRONE]["metrics"]


# ------------------------------------------------------------------------------------ rate reward
def test_rate_reward_by_hand() -> None:
    cfg = RewardConfig(kind="rate", rate_failure=0.5)
    common = dict(done=1, n=3, utility=0.3, clock=20.0, energy_start=60.0, capacity=60.0)
    assert stage_reward(cfg, "obs", **common, gain=0.3, elapsed=17.0, rate=0.01) == pytest.approx(0.3 - 0.17)
    assert stage_reward(cfg, "chg", **common, elapsed=12.5, rate=0.002) == pytest.approx(-0.025)
    assert stage_reward(cfg, "end", **common, elapsed=10.0, rate=0.0) == 0.0
    assert stage_reward(cfg, "fail", **common, paid=0.21, rate=0.01) == pytest.approx(-0.71)


def test_a_success_returns_utility_minus_rho_time_and_the_trace_is_unchanged() -> None:
    """GRD on SA1 test deployments: the return is u(E) - rho t(E) (rho constant or changed mid-episode
    stage by stage, the sum of each stage's rho x its time), and the metrics are the paper env's."""
    rate_env = DroneChargerParallelEnv(scenario="SA1", split="test", reward="rate")
    paper_env = DroneChargerParallelEnv(scenario="SA1", split="test")
    checked = 0
    for d in load_deployments("SA1", "test")[:6]:
        _, want = play_grd(paper_env, d)
        rate_env.set_rate(0.0025)
        total, got = play_grd(rate_env, d)
        assert got == want
        if got["success"]:
            assert total == pytest.approx(got["utility"] - 0.0025 * got["total_time"], rel=1e-12)
            checked += 1
        rate_env.set_rate(0.0)
        assert play_grd(rate_env, d)[0] == pytest.approx(got["utility"] if got["success"] else -1.0)
    assert checked >= 4


def test_a_failure_returns_minus_rate_failure_whenever_it_happens() -> None:
    """Always observing depletes the battery of SA4 deployments after a few PoIs: the episode returns
    exactly -rate_failure, whatever it was paid before (and whatever rho was)."""
    for rate_failure, rho in ((1.0, 0.0), (2.5, 0.004)):
        env = DroneChargerParallelEnv(
            scenario="SA4", reward_config=RewardConfig(kind="rate", rate_failure=rate_failure)
        )
        env.set_rate(rho)
        for seed in range(3):
            env.reset(seed=seed)
            total, stages, infos = 0.0, 0, {}
            while env.agents:
                _, rewards, _, _, infos = env.step(
                    {DRONE: (1, np.array([8.0], np.float32)), CHARGER: (0, np.array([0.0], np.float32))}
                )
                total += rewards[DRONE]
                stages += 1
            assert infos[DRONE]["metrics"]["failed"] and stages > 1
            assert total == pytest.approx(-rate_failure, abs=1e-12)
            assert env.sim.failure_reward() == pytest.approx(-env.sim.paid - rate_failure)


def test_set_rate_refusals() -> None:
    env = DroneChargerParallelEnv(scenario="SA1", reward="rate")
    for bad in (-1e-3, math.nan, math.inf, True, "0.1"):
        with pytest.raises(ConfigError, match=r"rate \(.*\) must be a finite number >= 0"):
            env.set_rate(bad)
    with pytest.raises(ConfigError, match="set_rate needs reward='rate'; this env's reward is 'paper'"):
        DroneChargerParallelEnv(scenario="SA1").set_rate(0.001)
    with pytest.raises(ConfigError, match="set_rate needs reward='rate'"):
        JointVectorEnv(num_envs=2, scenario="SA1", reward="sparse").set_rate(0.001)
    with pytest.raises(ConfigError, match=r"rate_failure \(-1\) must be a finite number >= 0 \(utility\)"):
        RewardConfig(kind="rate", rate_failure=-1)


# ------------------------------------------------------------------------------------ relative observation
def test_relative_observation_by_hand(hand) -> None:
    """The hand deployment (conftest): depot (500, 500), PoIs 250 apart, c1 = (750, 1000)."""
    env = DroneChargerParallelEnv(deployment=hand, observation="relative")
    obs, _ = env.reset(seed=0)
    n, m = 3, 2
    r = spec_size(n, m)
    vec = obs[DRONE]
    assert vec.shape == (observation_size(n, m, "relative"),) == (r + 3 + 3 * m,)
    spec = DroneChargerParallelEnv(deployment=hand).reset(seed=0)[0][DRONE]
    assert np.array_equal(vec[:r], spec)  # SPEC's vector first, unchanged
    to_c1 = math.hypot(250.0, 500.0) / 25.0
    expected = [10.0 / 60, (60 - 10 - 4) / 60, 1.0]  # next PoI: 10 time units away, observe tau_min 4
    expected += [0.0, 1.0, 0.0]  # c0: here; full battery left; the charger is there
    expected += [to_c1 / 60, (60 - to_c1) / 60, math.hypot(250.0, 500.0) / 10.0 / 60]
    np.testing.assert_allclose(vec[r:], expected, rtol=1e-6)
    obs, *_ = env.step({DRONE: (1, np.array([6.0], np.float32)), CHARGER: (1, np.array([0.0], np.float32))})
    vec = obs[DRONE][
        r:
    ]  # at p1 = (500, 750) with 60 - 10 - 6 = 44 left; charger heading to c1; stage 1 of 12
    to_c1 = math.hypot(250.0, 250.0) / 25.0
    expected = [
        10.0 / 60,
        (44 - 10 - 4) / 60,
        11 / 12,
        10.0 / 60,
        (44 - 10) / 60,
        math.hypot(250.0, 500.0) / 10 / 60,
    ]
    expected += [to_c1 / 60, (44 - to_c1) / 60, 0.0]
    np.testing.assert_allclose(vec, expected, rtol=1e-6)


@pytest.mark.parametrize("scenario", ["SA1", "SR3"])
def test_relative_margins_agree_with_the_masks(scenario: str) -> None:
    """The signed energy margins are >= 0 exactly where the masks allow the move (masked random play)."""
    env = DroneChargerParallelEnv(scenario=scenario, observation="relative")
    rng = np.random.default_rng(0)
    m, r = env.m, spec_size(env.n, env.m)
    for seed in range(20):
        obs, infos = env.reset(seed=seed)
        while env.agents:
            rel = obs[DRONE][r:].astype(np.float64)
            assert (rel[1] >= -1e-6) == bool(infos[DRONE]["action_mask"][1])
            assert np.array_equal(rel[3 + 1 :: 3] >= -1e-6, infos[CHARGER]["action_mask"].astype(bool))
            allowed = np.flatnonzero(infos[CHARGER]["action_mask"])
            a = int(infos[DRONE]["action_mask"][1]) if rng.random() < 0.7 else 0
            ck = int(rng.choice(allowed)) if allowed.size else 0
            obs, _, _, _, infos = env.step(
                {
                    DRONE: (a, np.array([rng.uniform(4, 8)], np.float32)),
                    CHARGER: (ck, np.array([10.0], np.float32)),
                }
            )
            assert m == len(infos[CHARGER]["action_mask"])


@pytest.mark.parametrize("scenario", ["SA1", "SR4"])
def test_checkers_with_the_options(scenario: str) -> None:
    """PettingZoo's parallel API test and Gymnasium's check_env: spaces, dtypes, observations in
    the space over whole episodes, with both options on."""
    parallel_api_test(
        dcm.parallel_env(scenario=scenario, observation="relative", reward="rate"), num_cycles=200
    )
    env = gym.make(dcm.JOINT_ID, scenario=scenario, observation="relative", reward="rate")
    gym.utils.env_checker.check_env(env.unwrapped, skip_render_check=True)
    env.unwrapped.set_rate(0.002)
    obs, info = env.reset(seed=1)
    for _ in range(300):
        assert env.observation_space.contains(obs)
        obs, _, term, trunc, info = env.step(env.action_space.sample(mask=info["action_mask"]))
        if term or trunc:
            obs, info = env.reset()


def test_every_front_end_takes_the_options() -> None:
    n, m = 10, 4
    size = observation_size(n, m, "relative")
    made = {
        "parallel": dcm.parallel_env(scenario="SA1", observation="relative", reward="rate").observation_space(
            DRONE
        ),
        "make": gym.make(
            dcm.JOINT_ID, scenario="SA1", observation="relative", reward="rate"
        ).observation_space,
        "discrete": gym.make(dcm.JOINT_DISCRETE_ID, scenario="SA1", observation="relative").observation_space,
        "box": gym.make(dcm.JOINT_BOX_ID, scenario="SA1", observation="relative").observation_space,
        "vector": JointVectorEnv(num_envs=3, scenario="SA1", observation="relative").single_observation_space,
        "make_vec": gym.make_vec(
            dcm.JOINT_ID,
            num_envs=2,
            vectorization_mode="vector_entry_point",
            scenario="SA1",
            observation="relative",
        ).single_observation_space,
        "parallel_vector": ParallelVectorEnv(
            num_envs=2, scenario="SA1", observation="relative"
        ).observation_space(DRONE),
    }
    for name, space in made.items():
        assert space.shape == (size,), name
    venv = JointDiscreteVectorEnv(num_envs=2, scenario="SA1", reward="rate")
    venv.set_rate(0.003)
    assert venv.rate == venv.joint.rate == venv.sim.rate == 0.003
    joint = gym.make(dcm.JOINT_ID, scenario="SA1", reward="rate")
    joint.get_wrapper_attr("set_rate")(0.001)
    assert joint.unwrapped.rate == joint.unwrapped.parallel.rate == 0.001


BAD = [
    ("observation", "polar", r"observation \('polar'\) must be one of \['spec', 'relative'\]"),
    ("reward", "dense", r"reward \('dense'\) must be one of \['paper', 'sparse', 'rate'\]"),
]


@pytest.mark.parametrize(("option", "value", "match"), BAD)
def test_invalid_values_name_the_option_the_value_and_the_allowed_ones(option, value, match) -> None:
    builders = {
        "parallel": lambda **kw: dcm.parallel_env(scenario="SA1", **kw),
        "joint": lambda **kw: JointEnv(scenario="SA1", **kw),
        "make": lambda **kw: gym.make(dcm.JOINT_ID, scenario="SA1", **kw),
        "make_discrete": lambda **kw: gym.make(dcm.JOINT_DISCRETE_ID, scenario="SA1", **kw),
        "vector": lambda **kw: JointVectorEnv(num_envs=2, scenario="SA1", **kw),
        "make_vec": lambda **kw: gym.make_vec(
            dcm.JOINT_ID, num_envs=2, vectorization_mode="vector_entry_point", scenario="SA1", **kw
        ),
        "parallel_vector": lambda **kw: ParallelVectorEnv(num_envs=2, scenario="SA1", **kw),
    }
    for name, build in builders.items():
        with pytest.raises(ConfigError, match=match):
            build(**{option: value})
        assert name


# ------------------------------------------------------------------------------------ vector = sync
@pytest.mark.parametrize(
    ("env_id", "scenario"), [(dcm.JOINT_ID, "SA1"), (dcm.JOINT_ID, "SR4"), (dcm.JOINT_DISCRETE_ID, "SA2")]
)
def test_vector_matches_sync_with_both_options_and_a_changing_rho(env_id: str, scenario: str) -> None:
    """The native vector env against Gymnasium's sync vector env, stage by stage, with
    ``reward="rate"`` and ``observation="relative"``; rho set on both, and changed mid-run."""
    kwargs = dict(scenario=scenario, reward="rate", observation="relative")
    ref = gym.make_vec(env_id, num_envs=8, vectorization_mode="sync", **kwargs)
    ours = gym.make_vec(env_id, num_envs=8, vectorization_mode="vector_entry_point", **kwargs)
    assert ours.single_observation_space == ref.single_observation_space
    rng = np.random.default_rng(7)
    styles = np.arange(8) % 4
    obs_ref, info_ref = ref.reset(seed=7)
    obs, info = ours.reset(seed=7)
    assert_values_equal(obs_ref, obs, "obs")
    ended = 0
    for t in range(200):
        if t % 50 == 0:
            rho = [0.0, 0.004, 0.0012, 0.0025][t // 50]
            ref.call("set_rate", rho)
            ours.set_rate(rho)
        mask = info["action_mask"] if env_id == dcm.JOINT_ID else info["joint_action_mask"]
        a_dis, times = joint_actions(rng, mask, ours.m, styles, [e.unwrapped.sim for e in ref.envs])
        actions = (a_dis, times) if env_id == dcm.JOINT_ID else a_dis * 3 + rng.integers(3, size=8)
        *out_ref, info_ref = ref.step(actions)
        *out, info = ours.step(actions)
        for name, want, got in zip(("obs", "reward", "terminated", "truncated"), out_ref, out, strict=True):
            assert_values_equal(want, got, name)
        assert_infos_equal(info_ref, info)
        ended += int(np.sum(out[2] | out[3]))
    assert ended > 10


def test_vector_state_without_the_new_field_still_loads() -> None:
    """A vector-env state saved before ``paid`` existed (a checkpoint of a run in progress) loads,
    with the field at zero, and continues."""
    env = JointVectorEnv(num_envs=3, scenario="SA1", reward="rate")
    env.reset(seed=0)
    state = env.state_dict()
    del state["sim"]["paid"]
    other = JointVectorEnv(num_envs=3, scenario="SA1", reward="rate")
    other.load_state_dict(state)
    assert not other.sim.paid.any()
    other.step((np.full(3, other.m), np.full((3, 1), 6.0)))


# ------------------------------------------------------------------------------------ the record
class _Recorded:
    """A policy that declares a training record and plays GRD's moves from the env it is given."""

    def __init__(self, record) -> None:
        self.training_record = record
        self._grd = GRDPolicy()

    def reset(self, env) -> None:
        self.env = env
        self._grd.reset(env)

    def act(self, observations, infos):
        return self._grd.act(observations, infos)


def test_training_record_defaults_and_refusals() -> None:
    assert training_record(GRDPolicy()) == {"env": {}, "train_distribution": "split"}
    record = training_record(_Recorded({"env": {"reward": "rate", "observation": "spec"}}))
    assert record == {"env": {"reward": "rate"}, "train_distribution": "split"}
    assert env_options(reward="paper", observation="relative") == {"observation": "relative"}
    for bad, match in (
        ({"env": {"reward": "dense"}}, r"reward \('dense'\) must be one of"),
        ({"env": {"gamma": "x"}}, r"env option \('gamma'\) is not one of \['reward', 'observation'\]"),
        (
            {"train_distribution": "mine"},
            r"train_distribution \('mine'\) must be one of \['split', 'generator'\]",
        ),
        ({"seed": 3}, r"unknown keys \['seed'\]"),
        ("relative", "must be a dict"),
    ):
        with pytest.raises(ConfigError, match=match):
            training_record(_Recorded(bad))


def test_episodes_run_on_the_observation_the_policy_was_trained_with() -> None:
    d = load_deployments("SA1", "test")[0]
    policy = _Recorded({"env": {"observation": "relative", "reward": "rate"}})
    assert policy_observation(policy) == "relative"
    rec = run_episode(policy, d, seed=0)
    assert policy.env.observation == "relative" and policy.env.reward_config.kind == "paper"
    assert rec.stages == run_episode(GRDPolicy(), d, seed=0).stages
    with pytest.raises(
        ConfigError, match=r"env observation \('spec'\) is not the one the policy was trained"
    ):
        run_episode(policy, d, env=DroneChargerParallelEnv(deployment=d))


def test_submission_fields() -> None:
    learned = protocol.Competitor("L", "learned", "1", lambda s, c: GRDPolicy(), knowledge="none")
    heuristic = protocol.Competitor("H", "heuristic", "1", lambda s, c: GRDPolicy(), knowledge="rules")
    default = {"env": {}, "train_distribution": "split"}
    rate = {"env": {"reward": "rate"}, "train_distribution": "generator"}
    assert protocol.submission_fields(learned, [default, default]) == default
    assert protocol.submission_fields(learned, [rate]) == rate
    assert protocol.submission_fields(heuristic, [default]) == {}
    with pytest.raises(ConfigError, match="trained differently"):
        protocol.submission_fields(learned, [default, rate])
