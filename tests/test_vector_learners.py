"""Learners on the native vector env: the PPO core (HPPO, PPO-Mask) and the SB3 ``VecEnv`` adapter."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan, VecMonitor

from drone_charger_marl.errors import ConfigError, InvalidActionError
from drone_charger_marl.joint import BoxJointActions, DiscreteJointActions, JointEnv
from drone_charger_marl.sb3_vec import SB3JointVecEnv

pytestmark = pytest.mark.usefixtures("one_torch_thread")


# ----------------------------------------------------------------------------------- SB3 adapter
@pytest.mark.parametrize("kind", ["discrete", "box"])
def test_sb3_adapter_matches_dummy_vec_env(kind: str) -> None:
    b = 3
    wrap = DiscreteJointActions if kind == "discrete" else BoxJointActions
    ours = SB3JointVecEnv(b, actions=kind, scenario="SA1")
    ref = DummyVecEnv([lambda: wrap(JointEnv(scenario="SA1")) for _ in range(b)])
    assert ours.action_space == ref.action_space and ours.observation_space == ref.observation_space
    ours.seed(7)
    ref.seed(7)
    assert np.array_equal(ours.reset(), ref.reset())
    rng = np.random.default_rng(0)
    ends = truncations = 0
    for t in range(250):
        if kind == "discrete":
            masks = np.stack(ours.env_method("action_masks"))
            assert np.array_equal(masks, np.stack(ref.env_method("action_masks"))), t
            actions = np.array([rng.choice(np.flatnonzero(row)) for row in masks])
        else:
            actions = rng.uniform(-1.2, 1.2, (b, 2)).astype(np.float32)
        o1, r1, d1, i1 = ours.step(actions)
        o2, r2, d2, i2 = ref.step(actions)
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2), t
        assert r1.dtype == np.float32 and d1.dtype == np.bool_ and len(i1) == b
        for i in np.flatnonzero(d1).tolist():
            ends += 1
            truncations += i1[i]["TimeLimit.truncated"]
            assert np.array_equal(i1[i]["terminal_observation"], i2[i]["terminal_observation"])
            assert i1[i]["TimeLimit.truncated"] == i2[i]["TimeLimit.truncated"]
            assert i1[i]["metrics"] == i2[i]["metrics"]
    assert ends > 10


def test_sb3_adapter_under_sb3_wrappers_and_maskable_ppo() -> None:
    from sb3_contrib import MaskablePPO
    from sb3_contrib.common.maskable.utils import get_action_masks, is_masking_supported

    env = VecMonitor(VecCheckNan(SB3JointVecEnv(4, scenario="SA1"), raise_exception=True))
    assert is_masking_supported(env)
    env.seed(0)
    env.reset()
    masks = get_action_masks(env)
    assert masks.shape == (4, env.action_space.n) and masks.dtype == np.int8  # the masks' one dtype
    model = MaskablePPO("MlpPolicy", env, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    assert model.num_timesteps == 256
    assert len(model.ep_info_buffer) > 0  # VecMonitor saw whole episodes through the adapter


def test_sb3_adapter_errors() -> None:
    with pytest.raises(ConfigError, match="actions"):
        SB3JointVecEnv(2, actions="hybrid", scenario="SA1")
    env = SB3JointVecEnv(2, scenario="SA1")
    env.reset()
    with pytest.raises(InvalidActionError, match="env 1"):
        env.step(np.array([0, 10_000]))
    with pytest.raises(AttributeError, match="env_method"):
        env.env_method("render")
    box = SB3JointVecEnv(2, actions="box", scenario="SA1")
    assert not box.has_attr("action_masks")
    box.reset()
    with pytest.raises(InvalidActionError, match="finite"):
        box.step(np.array([[0.0, 0.0], [np.nan, 0.0]]))


# ----------------------------------------------------------------------------------- PPO core
def test_ppo_num_envs_validated() -> None:
    from baselines.ppo.config import PPOConfig

    for bad in (0, -2, True, 2.0):
        with pytest.raises(ConfigError, match="num_envs"):
            PPOConfig(num_envs=bad)


@pytest.mark.parametrize("name", ["HPPO", "PPO-Mask"])
def test_ppo_core_collects_through_the_vector_env_only(name: str, tmp_path, monkeypatch) -> None:
    """A rollout is one ``JointVectorEnv.step`` per row for all envs: no single env, no simulator."""
    from baselines.ppo.config import budget_config
    from baselines.ppo.train import PPORun
    from drone_charger_marl.simulator import Simulator
    from drone_charger_marl.vector import JointVectorEnv

    calls = {"vector": 0, "single": 0}
    vector_step, sim_step = JointVectorEnv.step, Simulator.step

    def counted_vector(self, actions):
        calls["vector"] += 1
        return vector_step(self, actions)

    def counted_single(self, *args, **kwargs):
        calls["single"] += 1
        return sim_step(self, *args, **kwargs)

    monkeypatch.setattr(JointVectorEnv, "step", counted_vector)
    monkeypatch.setattr(Simulator, "step", counted_single)
    run = PPORun(name, "SA1", budget_config("smoke", 400, name, hidden=(16,)), 0, tmp_path)
    run.collector.start(0)
    taken, _ = run.collector.collect(run.buffer, run.cfg.n_steps, run.cfg.num_envs, run.gens.numpy)
    assert taken == run.cfg.num_envs * run.cfg.n_steps and calls == {"vector": run.cfg.n_steps, "single": 0}
