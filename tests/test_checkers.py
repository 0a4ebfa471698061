"""The libraries' own checkers on every scenario (PettingZoo, Gymnasium, SB3)."""

from __future__ import annotations

import warnings

import gymnasium
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import drone_charger_marl as dcm
from drone_charger_marl.joint import make_joint_box, make_joint_discrete


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        yield


@pytest.mark.parametrize("scenario", dcm.SCENARIOS)
def test_pettingzoo_parallel_api(scenario):
    parallel_api_test(dcm.parallel_env(scenario=scenario), num_cycles=300)


@pytest.mark.parametrize("scenario", dcm.SCENARIOS)
def test_pettingzoo_parallel_seed(scenario):
    parallel_seed_test(lambda: dcm.parallel_env(scenario=scenario), num_cycles=100)


@pytest.mark.parametrize("scenario", dcm.SCENARIOS)
def test_pettingzoo_aec_api(scenario):
    api_test(dcm.env(scenario=scenario), num_cycles=100)


@pytest.mark.parametrize("scenario", dcm.SCENARIOS)
def test_gymnasium_check_env_joint(scenario):
    env = gymnasium.make(dcm.JOINT_ID, scenario=scenario)
    gym_check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("scenario", dcm.SCENARIOS)
def test_sb3_check_env_adapters(scenario):
    sb3_check_env(make_joint_discrete(scenario=scenario))
    sb3_check_env(make_joint_box(scenario=scenario))


def test_gymnasium_make_ids():
    for env_id in (dcm.JOINT_ID, dcm.JOINT_DISCRETE_ID, dcm.JOINT_BOX_ID):
        env = gymnasium.make(env_id, scenario="SA1", split="test")
        obs, info = env.reset(seed=3)
        assert env.observation_space.contains(obs)
        expected = {dcm.JOINT_ID: (8,), dcm.JOINT_DISCRETE_ID: (24,)}.get(env_id)  # the space's own
        assert info["action_mask"].shape == expected if expected else "action_mask" not in info
        env.step(env.action_space.sample())


def test_render_modes():
    env = dcm.parallel_env(scenario="SA1", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype.name == "uint8"
    assert frame.std() > 0  # something was drawn
    text = dcm.parallel_env(scenario="SA1", render_mode="ansi")
    text.reset(seed=0)
    assert "drone" in text.render() and "charger" in text.render()
