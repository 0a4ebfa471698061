"""HaDMC's learner option ``demonstrations``: GRD-ED's episodes in the latent space, TD3+BC."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

import hadmc.trainer as trainer_module
from baselines.common.loop import LoopConfig
from baselines.common.networks import TwinCritic
from baselines.common.seeding import make_generators
from baselines.common.splits import train_eval_split
from baselines.common.td3 import TD3, TD3Hyperparameters
from baselines.common.time_map import TimeMap
from baselines.grd_ed import GRDEDPolicy
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.errors import CheckpointError, ConfigError
from drone_charger_marl.joint import JointEnv
from hadmc.agent import HaDMCAgent
from hadmc.config import HaDMCConfig
from hadmc.demonstrations import DEMONSTRATORS, collect_demonstrations
from hadmc.policy import HaDMCPolicy
from hadmc.shield import Shield
from hadmc.trainer import train_hadmc

torch.set_num_threads(1)

TINY = dict(
    pretrain_buffer_size=300, pretrain_steps=5, pretrain_batch_size=64, batch_size=32, eval_every=1000,
    checkpoint_every=300, eval_deployments=2, hidden=(16, 16), decoder_hidden=(16, 16), demo_batch_size=16,
)  # fmt: skip


def test_options_are_off_by_default_and_validated() -> None:
    cfg = HaDMCConfig()
    assert cfg.demonstrations == "" and cfg.demo_batch_size == 64 and cfg.bc_alpha == 2.5
    with pytest.raises(ConfigError, match=r"demonstrations \('GRD'\)"):
        HaDMCConfig(demonstrations="GRD")
    with pytest.raises(ConfigError, match=r"demo_batch_size \(0\)"):
        HaDMCConfig(demo_batch_size=0)
    with pytest.raises(ConfigError, match=r"bc_alpha \(-1\.0\)"):
        HaDMCConfig(bc_alpha=-1.0)
    with pytest.raises(ConfigError, match="demo_labels"):
        HaDMCConfig(demo_labels=True)
    with pytest.raises(ConfigError, match="bc_alpha"):
        TD3Hyperparameters(1e-3, 1e-3, 0.99, 5e-3, 2, 0.2, 0.5, bc_alpha=-0.1)


def _agent(variant: str, scenario: str = "SA1") -> tuple[HaDMCAgent, JointEnv, list]:
    train_deps, _ = train_eval_split(scenario, 20)
    env = JointEnv(deployments=train_deps, reward="sparse")
    ranges = TimeMap.from_params(env.m, train_deps[0].params)
    shield = Shield.from_params(env.m, train_deps[0].params)
    cfg = HaDMCConfig(variant=variant, shield=True, reward="sparse", **{**TINY, "pretrain_steps": 0})
    agent = HaDMCAgent(
        cfg, env.observation_space.shape[0], ranges, make_generators(0), torch.device("cpu"), shield
    )
    return agent, env, train_deps


@pytest.mark.parametrize("variant", ["full", "no_aae"])
def test_a_latent_of_a_joint_action_decodes_to_it(variant: str) -> None:
    agent, env, _ = _agent(variant)
    dec = agent.decoder
    if dec.aae is not None:  # an untrained AAE reconstructs nothing; the discrete part still round-trips
        for a in range(2 * env.m):
            assert dec.decode_one(dec.latent_of(a, 0.3), None, agent.cfg.kappa1)[0] == a
        return
    for a in range(2 * env.m):
        for u in (-1.0, -0.2, 0.7, 1.0):
            assert dec.decode_one(dec.latent_of(a, u), None, agent.cfg.kappa1) == (a, pytest.approx(u))


def test_demonstrations_are_grd_ed_episodes_stored_as_the_loop_stores_its_own() -> None:
    agent, env, deps = _agent("no_aae")  # x is the time itself: the decoded episode is GRD-ED's exactly
    deps = deps[:6]
    loop_cfg = LoopConfig(
        total_steps=10_000, learning_starts=1, eval_every=10_000, checkpoint_every=10_000,
        reward_scale=1000.0, progress_reward=1.0,
    )  # fmt: skip
    buffer, scalars = collect_demonstrations("GRD-ED", agent, env, deps, loop_cfg)
    records = [run_episode(GRDEDPolicy(), d) for d in deps]
    assert len(buffer) == sum(len(r.stages) for r in records) == scalars["charts/demo_transitions"]
    assert scalars["charts/demo_decoded_as_demonstrated"] == 1.0
    assert scalars["charts/demo_objective"] == pytest.approx(
        np.mean([r.metrics["objective"] for r in records])
    )
    # the stored action of each stage decodes to the demonstrated joint action
    codes = agent.decoder.codes_np()
    demonstrated = [s["charger_0"][0] + env.m * s["drone_0"][0] for r in records for s in r.stages]
    nearest = [int(np.argmin(((codes - z) ** 2).sum(1))) for z in buffer.action[: len(buffer), :6]]
    assert nearest == demonstrated
    # the rewards are the loop's: sparse objective x 1000 at the end, + 1 in total for progress
    ends = np.flatnonzero(buffer.done[: len(buffer), 0])
    assert len(ends) == len(deps)
    first = buffer.reward[: ends[0] + 1, 0]
    n = deps[0].n
    assert first.sum() == pytest.approx(1000.0 * records[0].metrics["objective"] + 1.0, rel=1e-5)
    assert first[:-1].max() <= 1.0 / n + 1e-6


def test_td3_with_demonstrations_clones_them() -> None:
    """With bc_alpha = 0 the actor's loss is the cloning term alone: it learns the demonstrated actions."""
    gen = torch.Generator().manual_seed(0)
    actor = torch.nn.Sequential(
        torch.nn.Linear(3, 32), torch.nn.ReLU(), torch.nn.Linear(32, 2), torch.nn.Tanh()
    )
    hp = TD3Hyperparameters(1e-2, 1e-3, 0.9, 5e-3, 1, 0.0, 0.0, bc_alpha=0.0)
    td3 = TD3(actor, TwinCritic(3, 2, (16,)), hp, gen, torch.device("cpu"))
    obs = torch.rand(64, 3, generator=gen)
    demo_action = torch.stack([obs[:, 0] - 0.5, 0.5 - obs[:, 1]], dim=1)
    demo = {
        "obs": obs,
        "action": demo_action,
        "reward": torch.zeros(64, 1),
        "next_obs": obs,
        "done": torch.ones(64, 1),
    }
    replay = {k: v.clone() for k, v in demo.items()}
    replay["action"] = torch.rand(64, 2, generator=gen) * 2 - 1
    before = ((actor(obs) - demo_action) ** 2).mean().item()
    for _ in range(300):
        out = td3.update(replay, demo)
    assert "losses/behaviour_cloning" in out and out["losses/behaviour_cloning"] < 0.05 * before
    assert "losses/behaviour_cloning" not in td3.update(replay)


@pytest.mark.parametrize("labels", [False, True])
def test_a_run_with_demonstrations_spends_the_budget_and_resumes_exactly(
    tmp_path, monkeypatch, labels
) -> None:
    cfg = HaDMCConfig(
        demo_labels=labels,
        shield=True,
        reward="sparse",
        reward_scale=1000.0,
        demonstrations="GRD-ED",
        total_steps=3000,
        **TINY,
    )
    reference = train_hadmc("SA1", cfg, 0, tmp_path / "ref", device="cpu", progress=False)
    rows = list(csv.reader(open(tmp_path / "ref" / "metrics.csv")))[1:]
    demo_steps = int(float(next(r[2] for r in rows if r[1] == "charts/demo_transitions")))
    assert 0 < demo_steps < 3000 and reference.state.steps + demo_steps == 3000

    saves = []
    real_save = trainer_module.save_checkpoint

    def save_then_stop(*args, **kwargs):  # noqa: ANN002, ANN003
        real_save(*args, **kwargs)
        saves.append(1)
        if len(saves) == 2:  # the first checkpoint after step 0
            raise KeyboardInterrupt

    monkeypatch.setattr(trainer_module, "save_checkpoint", save_then_stop)
    with pytest.raises(KeyboardInterrupt):
        train_hadmc("SA1", cfg, 0, tmp_path / "run", device="cpu", progress=False)
    monkeypatch.setattr(trainer_module, "save_checkpoint", real_save)
    resumed = train_hadmc("SA1", cfg, 0, tmp_path / "run", device="cpu", resume=True, progress=False)
    assert resumed.state.steps == reference.state.steps
    ours = HaDMCPolicy(tmp_path / "run" / "policy_last.pt", "SA1").actor.state_dict()
    theirs = HaDMCPolicy(tmp_path / "ref" / "policy_last.pt", "SA1").actor.state_dict()
    assert all(torch.equal(ours[k], theirs[k]) for k in ours)
    with pytest.raises(CheckpointError, match="demonstrations"):
        train_hadmc(
            "SA1", HaDMCConfig(**{**cfg.to_dict(), "demonstrations": "", "demo_labels": False}), 0, tmp_path / "run",
            device="cpu", resume=True, progress=False,
        )  # fmt: skip


def test_demo_labels_are_the_demonstrators_actions_in_the_explored_states() -> None:
    agent, env, _ = _agent("no_aae")
    agent = HaDMCAgent(
        HaDMCConfig(**{**agent.cfg.to_dict(), "demonstrations": "GRD-ED", "demo_labels": True}),
        env.observation_space.shape[0], agent.ranges, make_generators(0), torch.device("cpu"), agent.shield,
    )  # fmt: skip
    expected = []

    def labeller():  # noqa: ANN202
        label = DEMONSTRATORS["GRD-ED"](env.sim)
        expected.append(label)
        return label

    agent.labeller = labeller
    obs, info = env.reset(seed=3)
    for _ in range(30):
        env_action, _ = agent.explore(obs, info["action_mask"])
        obs, _, term, trunc, info = env.step(env_action)
        if term or trunc:
            obs, info = env.reset()
    assert len(agent.labels) == 30 == len(expected) and None not in expected
    for row, (a_dis, time) in zip(agent.labels.action[:30], expected, strict=True):
        assert agent.decoder.decode_one(row, None, agent.cfg.kappa1) == (
            a_dis, pytest.approx(agent.ranges.to_unit(a_dis, time), abs=1e-6)
        )  # fmt: skip
