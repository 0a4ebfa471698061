"""Learners on the native vector env: HPPO's ``num_envs`` path and the SB3 ``VecEnv`` adapter."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan, VecMonitor

from drone_charger_marl.errors import CheckpointError, ConfigError, InvalidActionError
from drone_charger_marl.joint import BoxJointActions, DiscreteJointActions, JointEnv
from drone_charger_marl.sb3_vec import SB3JointVecEnv


@pytest.fixture(autouse=True)
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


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
    assert masks.shape == (4, env.action_space.n) and masks.dtype == np.bool_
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


# ----------------------------------------------------------------------------------- HPPO
def _cfg(steps: int = 400, **overrides):
    from baselines.hppo.config import budget_config

    return budget_config("smoke", steps, **overrides)


def test_hppo_num_envs_validated() -> None:
    from baselines.hppo.config import HPPOConfig

    for bad in (0, -2, True, 2.0):
        with pytest.raises(ConfigError, match="num_envs"):
            HPPOConfig(num_envs=bad)
    assert HPPOConfig().num_envs == 1


def test_hppo_vector_rollout_is_whole_episodes_per_env(tmp_path) -> None:
    from baselines.common.logger import RunLogger
    from baselines.hppo.train import HPPORun

    run = HPPORun("SA1", _cfg(num_envs=4), 0, tmp_path)
    run.logger = RunLogger(tmp_path)
    try:
        run.venv.reset(seed=0)
        ro = run._collect_vector()
    finally:
        run.logger.close()
    assert len(ro) >= 128 and run.counters["steps"] == len(ro)
    assert ro.episode_end[-1] and sum(ro.episode_end) == run.counters["episodes"]
    # each env's segment starts at a reset: the step after an episode end is a fresh episode
    starts = [0] + [t + 1 for t, e in enumerate(ro.episode_end[:-1]) if e]
    assert all(ro.obs[t][4] == 0.0 for t in starts)  # PoIs done / n is 0 at an episode's start
    assert all(ro.bootstrap[t] == 0.0 for t, e in enumerate(ro.episode_end) if not e)


def test_hppo_vector_resume_repeats_the_uninterrupted_run(tmp_path, monkeypatch) -> None:
    from baselines.hppo.train import HPPORun

    cfg = _cfg(num_envs=4)
    HPPORun("SA1", cfg, 3, tmp_path / "a").train()
    calls = []
    original = HPPORun.checkpoint

    def interrupted(self) -> None:
        original(self)
        calls.append(self.counters["steps"])
        if len(calls) == 1:
            raise KeyboardInterrupt

    monkeypatch.setattr(HPPORun, "checkpoint", interrupted)
    with pytest.raises(KeyboardInterrupt):
        HPPORun("SA1", cfg, 3, tmp_path / "b").train()
    monkeypatch.setattr(HPPORun, "checkpoint", original)
    HPPORun("SA1", cfg, 3, tmp_path / "b").train(resume=True)
    a = torch.load(tmp_path / "a" / "final.pt", weights_only=True)
    b = torch.load(tmp_path / "b" / "final.pt", weights_only=True)
    assert calls[0] < a["steps"] == b["steps"]
    assert all(torch.equal(a["actor"][k], b["actor"][k]) for k in a["actor"])


def test_hppo_checkpoint_without_num_envs_still_resumes(tmp_path) -> None:
    from baselines.common.checkpoint import load_checkpoint, save_checkpoint
    from baselines.hppo.train import RUN_KIND, HPPORun

    cfg = _cfg(150)
    HPPORun("SA1", cfg, 1, tmp_path).train()
    saved = load_checkpoint(tmp_path / "checkpoint.pt", (RUN_KIND,))
    del saved["config"]["num_envs"]  # as written before the field existed
    save_checkpoint(
        tmp_path / "checkpoint.pt", RUN_KIND, {k: v for k, v in saved.items() if k not in ("format", "kind")}
    )
    HPPORun("SA1", _cfg(300), 1, tmp_path).train(resume=True)
    with pytest.raises(CheckpointError, match="config"):
        HPPORun("SA1", _cfg(450, num_envs=2), 1, tmp_path).train(resume=True)
