"""The off-policy learners (HaDMC, HyAR, SB3's TD3 and DQN) on the vector env with an update-to-data
setting (``num_envs``, ``train_freq``, ``gradient_steps``): exact step counts, update counts,
resume, and the defaults' one update after every env step."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch

from baselines.common.logger import RunLogger
from baselines.common.loop import LoopConfig, OffPolicyLoop
from baselines.common.replay import ReplayBuffer
from baselines.common.seeding import make_generators
from drone_charger_marl.env import DroneChargerParallelEnv
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import JointEnv
from drone_charger_marl.standard_set import load_deployments
from drone_charger_marl.vector import JointVectorEnv
from hadmc.config import HaDMCConfig
from hadmc.trainer import train_hadmc

TINY_HADMC = dict(
    pretrain_buffer_size=600,
    pretrain_steps=30,
    pretrain_batch_size=128,
    batch_size=32,
    total_steps=1303,  # 600 of R_pi, then 703 of policy training: not a multiple of num_envs
    eval_every=300,
    checkpoint_every=200,
    eval_deployments=3,
    hidden=(32, 32),
    decoder_hidden=(32, 32),
    num_envs=8,
    gradient_steps=2,
)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


class Counter:
    """Training env stages: single-env steps and vector steps (``num_envs`` stages a call)."""

    def __init__(self) -> None:
        self.single = self.vector = self.evaluation = 0


@pytest.fixture
def count(monkeypatch, evaluating) -> Counter:
    c = Counter()
    single, vector = DroneChargerParallelEnv.step, JointVectorEnv.step

    def single_step(self: Any, *args: Any, **kwargs: Any) -> Any:
        if evaluating.on:
            c.evaluation += 1
        else:
            c.single += 1
        return single(self, *args, **kwargs)

    def vector_step(self: Any, *args: Any, **kwargs: Any) -> Any:
        c.vector += self.num_envs
        return vector(self, *args, **kwargs)

    monkeypatch.setattr(DroneChargerParallelEnv, "step", single_step)
    monkeypatch.setattr(JointVectorEnv, "step", vector_step)
    return c


# ------------------------------------------------------------------------------ pieces
def test_replay_add_batch_is_b_adds_in_order_and_wraps() -> None:
    rng = np.random.default_rng(0)
    one, batch = ReplayBuffer(7, 3, 2), ReplayBuffer(7, 3, 2)
    for b in (3, 5, 4):
        obs, act = rng.normal(size=(b, 3)).astype(np.float32), rng.normal(size=(b, 2)).astype(np.float32)
        rew, nxt, done = rng.normal(size=b), rng.normal(size=(b, 3)).astype(np.float32), rng.random(b) < 0.5
        for i in range(b):
            one.add(obs[i], act[i], float(rew[i]), nxt[i], bool(done[i]))
        batch.add_batch(obs, act, rew, nxt, done)
        assert (batch.pos, batch.size) == (one.pos, one.size)
        for name, array in one.sampled().items():
            assert np.array_equal(array, batch.sampled()[name]), name
    with pytest.raises(ConfigError, match="capacity 7"):
        batch.add_batch(*(np.zeros((8, k)) for k in (3, 2)), np.zeros(8), np.zeros((8, 3)), np.zeros(8))


@pytest.mark.parametrize("field", ["num_envs", "train_freq", "gradient_steps"])
def test_loop_config_refuses_bad_update_to_data_settings(field: str) -> None:
    with pytest.raises(ConfigError, match=rf"{field} \(0\) must be an integer >= 1"):
        LoopConfig(total_steps=10, learning_starts=1, eval_every=5, checkpoint_every=5, **{field: 0})
    cfg = LoopConfig(10, 1, 5, 5, train_freq=2, gradient_steps=3, num_envs=4)
    assert cfg.updates_per_env_step == 3 / 8


class _Recorder:
    """A fixed-action agent that records the env step of every update (its own replay size)."""

    def __init__(self) -> None:
        self.updated_at: list[int] = []
        self.replay_sizes: list[int] = []

    def explore(self, obs, mask):  # noqa: ANN001
        a = int(np.flatnonzero(mask)[-1])
        return (a, np.array([5.0], dtype=np.float32)), np.zeros(2, dtype=np.float32)

    def explore_batch(self, obs, masks):  # noqa: ANN001
        a = np.array([np.flatnonzero(m)[-1] for m in masks])
        return (a, np.full((len(a), 1), 5.0, dtype=np.float32)), np.zeros((len(a), 2), dtype=np.float32)

    def greedy(self, obs, mask):  # noqa: ANN001
        return self.explore(obs, mask)[0]

    def update(self, replay):  # noqa: ANN001
        self.replay_sizes.append(len(replay))
        return {}


def _record(tmp_path, **cfg: Any) -> tuple[_Recorder, Any]:
    deps = load_deployments("SA1", "train")
    agent = _Recorder()
    replay = ReplayBuffer(10_000, int(JointEnv(deployments=deps).observation_space.shape[0]), 2)
    loop_cfg = LoopConfig(eval_every=10_000, checkpoint_every=10_000, **cfg)
    logger = RunLogger(tmp_path)
    loop = OffPolicyLoop(
        JointEnv(deployments=deps), agent, replay, loop_cfg, make_generators(0), logger, deps[:1],
        lambda s: None, lambda s: None, 0,
    )  # fmt: skip
    try:
        state = loop.run(progress=False)
    finally:
        logger.close()
    return agent, state


def test_the_defaults_update_once_after_every_env_step_from_learning_starts(tmp_path) -> None:
    agent, state = _record(tmp_path, total_steps=50, learning_starts=10)
    assert agent.replay_sizes == list(range(10, 51))  # one update after each of steps 10..50
    assert state.updates == 41 and state.steps == 50


def test_train_freq_and_gradient_steps_are_sb3s(tmp_path) -> None:
    """One env: a round of 2 updates after every 3rd env step; 4 envs: after every 3rd vector step
    (12 env steps), and the run ends on the budget with a partial last step (50 = 12 * 4 + 2)."""
    one, _ = _record(tmp_path / "a", total_steps=50, learning_starts=10, train_freq=3, gradient_steps=2)
    assert one.replay_sizes == [n for n in range(12, 51, 3) for _ in range(2)]
    four, state = _record(
        tmp_path / "b", total_steps=50, learning_starts=10, train_freq=3, gradient_steps=2, num_envs=4
    )
    assert four.replay_sizes == [12, 12, 24, 24, 36, 36, 48, 48]  # loop steps 3, 6, 9, 12 (not the 13th)
    assert state.steps == 50


def test_a_vector_loop_needs_an_agent_that_acts_in_batches(tmp_path) -> None:
    deps = load_deployments("SA1", "train")
    env = JointEnv(deployments=deps)
    replay = ReplayBuffer(100, int(env.observation_space.shape[0]), 2)
    agent = _Recorder()
    agent.explore_batch = None  # type: ignore[assignment]
    with pytest.raises(ConfigError, match=r"num_envs \(200\) must be at most the replay's capacity \(100\)"):
        OffPolicyLoop(
            env, agent, replay, LoopConfig(10, 1, 5, 5, num_envs=200), make_generators(0), None,  # type: ignore[arg-type]
            [], lambda s: None, lambda s: None, 0,
        )  # fmt: skip
    with pytest.raises(ConfigError, match=r"num_envs \(4\) > 1 needs an agent with explore_batch"):
        OffPolicyLoop(
            env, agent, replay, LoopConfig(10, 1, 5, 5, num_envs=4), make_generators(0), None,  # type: ignore[arg-type]
            [], lambda s: None, lambda s: None, 0,
        )  # fmt: skip


# ------------------------------------------------------------------------------ HaDMC
def test_hadmc_on_the_vector_env_takes_exactly_the_budget(tmp_path, count: Counter) -> None:
    cfg = HaDMCConfig(**TINY_HADMC)
    result = train_hadmc("SA1", cfg, 0, tmp_path, device="cpu", progress=False)
    assert count.single == 600  # R_pi's random collection, on one env
    assert count.vector == 703  # 87 steps of 8 envs, then one of 7
    assert result.state.steps == 1303 and count.evaluation > 0
    # a round of 2 updates after each of the 88 loop steps from the one whose replay reaches 32
    assert result.state.updates == 2 * (88 - 3)


def test_hadmc_vector_resume_repeats_the_uninterrupted_run(tmp_path, stop_loop_at) -> None:
    cfg = HaDMCConfig(**TINY_HADMC)
    train_hadmc("SA1", cfg, 3, tmp_path / "a", device="cpu", progress=False)
    saved = stop_loop_at(1000)
    with pytest.raises(KeyboardInterrupt):
        train_hadmc("SA1", cfg, 3, tmp_path / "b", device="cpu", progress=False)
    assert 1000 <= saved[-1] < 1303 and saved[-1] % 8 == 600 % 8  # mid-run, at a vector-step boundary
    train_hadmc("SA1", cfg, 3, tmp_path / "b", device="cpu", progress=False, resume=True)
    a = torch.load(tmp_path / "a" / "checkpoint.pt", weights_only=True)
    b = torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=True)
    assert a["loop"]["counters"] == b["loop"]["counters"]
    for part in ("actor", "critic", "actor_target", "critic_target"):
        sa, sb = a["agent"]["td3"][part], b["agent"]["td3"][part]
        assert all(torch.equal(sa[k], sb[k]) for k in sa), part
    assert all(torch.equal(a["replay"][k], b["replay"][k]) for k in ("obs", "action", "reward"))


def test_hadmc_batched_acting_obeys_the_masks_and_ranges() -> None:
    from hadmc.agent import build_for_scenario

    cfg = HaDMCConfig(**TINY_HADMC)
    setup = build_for_scenario(cfg, "SA1", make_generators(0), torch.device("cpu"))
    venv = JointVectorEnv(num_envs=8, deployments=setup.train)
    obs, info = venv.reset(seed=0)
    for _ in range(20):
        masks = venv.action_masks()
        (a_dis, times), stored = setup.agent.explore_batch(obs, masks)
        assert stored.shape == (8, cfg.kappa1 + cfg.kappa2) and np.all(np.abs(stored) <= 1.0)
        assert all(masks[i, a_dis[i]] or not masks[i].any() for i in range(8))
        greedy = [setup.agent.to_env_action(stored[i], masks[i]) for i in range(8)]
        assert [g[0] for g in greedy] == a_dis.tolist()  # the batched decode is the per-row one
        np.testing.assert_allclose([g[1][0] for g in greedy], times[:, 0], rtol=1e-5)
        obs, _, term, trunc, _ = venv.step((a_dis, times))
        if (term | trunc).any():
            venv.reset(options={"reset_mask": term | trunc})
            obs = venv.sim.obs.copy()


# ------------------------------------------------------------------------------ HyAR
def test_hyar_on_the_vector_env_takes_exactly_the_budget_and_resumes(tmp_path, count, stop_loop_at) -> None:
    from baselines.hyar.config import budget_config
    from baselines.hyar.train import train

    cfg = budget_config("smoke", 651, num_envs=4, gradient_steps=2, checkpoint_every=100)
    train("SA1", cfg, 1, tmp_path / "a", device="cpu")
    assert (count.single, count.vector) == (0, 651)
    stop_loop_at(400)  # past the warm-up (200) and the representation's pre-training
    with pytest.raises(KeyboardInterrupt):
        train("SA1", cfg, 1, tmp_path / "b", device="cpu")
    train("SA1", cfg, 1, tmp_path / "b", device="cpu", resume=True)
    a = torch.load(tmp_path / "a" / "policy_last.pt", weights_only=True)
    b = torch.load(tmp_path / "b" / "policy_last.pt", weights_only=True)
    for part in ("actor", "vae"):
        assert all(torch.equal(a[part][k], b[part][k]) for k in a[part]), part


# ------------------------------------------------------------------------------ SB3
@pytest.mark.parametrize("name", ["TD3", "DQN"])
def test_sb3_on_the_vector_env_takes_exactly_the_budget_and_resumes(
    name, tmp_path, count, monkeypatch
) -> None:
    from baselines import sb3_agents

    cfg = sb3_agents.budget_config(
        name, "smoke", 480, num_envs=4, gradient_steps=2, checkpoint_every=120, learning_starts=64
    )
    sb3_agents.train(name, "SA1", cfg, 2, tmp_path / "a")
    assert (count.single, count.vector) == (0, 480)
    original = sb3_agents.SB3Run.checkpoint

    def checkpoint_then_stop(self) -> None:  # noqa: ANN001
        original(self)
        if 240 <= self.model.num_timesteps < cfg.total_steps:
            raise KeyboardInterrupt

    monkeypatch.setattr(sb3_agents.SB3Run, "checkpoint", checkpoint_then_stop)
    with pytest.raises(KeyboardInterrupt):
        sb3_agents.train(name, "SA1", cfg, 2, tmp_path / "b")
    monkeypatch.setattr(sb3_agents.SB3Run, "checkpoint", original)
    stopped = torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=True)
    assert 240 <= stopped["num_timesteps"] < 480 and len(stopped["episode"]["return"]) == 4
    sb3_agents.train(name, "SA1", cfg, 2, tmp_path / "b", resume=True)
    a = torch.load(tmp_path / "a" / "final.pt", weights_only=True)["policy"]
    b = torch.load(tmp_path / "b" / "final.pt", weights_only=True)["policy"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_sb3_refuses_a_budget_that_is_not_whole_vector_steps() -> None:
    from baselines import sb3_agents

    with pytest.raises(ConfigError, match=r"total_steps \(2001\) must be a multiple of num_envs \(16\)"):
        sb3_agents.budget_config("TD3", "smoke", 2001, num_envs=16)
