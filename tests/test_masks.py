"""Every registered id and adapter reports masks over its own action space, in one dtype (int8),
and sb3-contrib's MaskablePPO trains and predicts on ``JointDiscrete-v1`` with no glue."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import drone_charger_marl as dcm

IDS = sorted(i for i in gym.registry if i.startswith("drone_charger_marl/"))


def discrete_part(space: spaces.Space) -> spaces.Discrete | None:
    """The Discrete a mask is over: the space itself, a Tuple's first part, or None (a Box)."""
    if isinstance(space, spaces.Discrete):
        return space
    if isinstance(space, spaces.Tuple):
        return space[0]
    return None


def test_every_id_is_covered() -> None:
    assert IDS == sorted([dcm.JOINT_ID, dcm.JOINT_DISCRETE_ID, dcm.JOINT_BOX_ID])


@pytest.mark.parametrize("env_id", IDS)
def test_masks_match_the_action_space(env_id: str) -> None:
    env = gym.make(env_id, scenario="SA2", split="test")
    m = env.unwrapped.m
    discrete = discrete_part(env.action_space)
    obs, info = env.reset(seed=1)
    for _ in range(40):
        assert info["joint_action_mask" if env_id != dcm.JOINT_ID else "action_mask"].shape == (2 * m,)
        if discrete is None:  # JointBox-v1: no mask over a Box, MaskablePPO does not apply
            assert "action_mask" not in info
            assert info["joint_action_mask"].dtype == np.int8
            with pytest.raises(AttributeError):
                env.get_wrapper_attr("action_masks")
            action = env.action_space.sample()
        else:
            mask = info["action_mask"]
            assert len(mask) == discrete.n and mask.dtype == np.int8
            method = env.get_wrapper_attr("action_masks")()  # what SB3's DummyVecEnv calls
            assert method.dtype == np.int8
            np.testing.assert_array_equal(method, mask)
            if isinstance(env.action_space, spaces.Discrete):
                action = env.action_space.sample(mask=mask)  # Gymnasium takes the int8 mask as is
            else:
                action = (int(discrete.sample(mask=mask)), np.array([6.0], np.float32))
        obs, _, term, trunc, info = env.step(action)
        if term or trunc:
            obs, info = env.reset()


@pytest.mark.parametrize("env_id", IDS)
def test_every_id_has_a_vector_entry_point(env_id: str) -> None:
    venv = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", scenario="SA1")
    single = gym.make(env_id, scenario="SA1")
    assert venv.single_action_space == single.action_space
    _, info = venv.reset(seed=0)
    discrete = discrete_part(single.action_space)
    if discrete is None:
        assert "action_mask" not in info and info["joint_action_mask"].shape == (3, 2 * venv.m)
    else:
        assert info["action_mask"].shape == (3, discrete.n) and info["action_mask"].dtype == np.int8
        np.testing.assert_array_equal(venv.action_masks(), info["action_mask"])
    venv.step(venv.action_space.sample())


def test_maskable_ppo_on_joint_discrete_with_no_glue() -> None:
    torch = pytest.importorskip("torch")
    from sb3_contrib import MaskablePPO

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        env = gym.make(dcm.JOINT_DISCRETE_ID, scenario="SA1")
        model = MaskablePPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=1, seed=0, device="cpu")
        model.learn(256)
        assert model.num_timesteps == 256
        obs, info = env.reset(seed=0)
        for _ in range(30):
            action, _ = model.predict(obs, action_masks=info["action_mask"], deterministic=True)
            assert info["action_mask"][int(action)] == 1  # the masked choice is an allowed one
            obs, _, term, trunc, info = env.step(action)
            if term or trunc:
                break
    finally:
        torch.set_num_threads(threads)
