"""The PPO core (``baselines.ppo``, HPPO and PPO-Mask): GAE against a hand computation, masks and
time ranges, the exact budget count (a cut last rollout included), exact resume from a checkpoint
taken mid-episode, determinism, the vector env's state round trip, and policies that play
verifiable observation-only episodes. Tiny networks and rollouts: each test takes seconds."""

from __future__ import annotations

import csv
import math
import pathlib

import numpy as np
import pytest
import torch

from baselines.common.checkpoint import load_checkpoint
from baselines.ppo.agent import PPOAgent
from baselines.ppo.config import PPOConfig, budget_config, competitor_config
from baselines.ppo.networks import ActionLayout
from baselines.ppo.rollout import RolloutBuffer, gae
from baselines.ppo.train import POLICY_KIND, RUN_KIND, PPORun
from drone_charger_marl.episodes import replay_stages, run_episode
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.standard_set import load_deployments
from drone_charger_marl.vector import JointVectorEnv
from leaderboard.competitors import get_competitor

NAMES = ("HPPO", "PPO-Mask")


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def tiny(name: str, steps: int = 301, **overrides) -> PPOConfig:
    """8 envs x 8 steps a rollout, 16-wide networks: 301 steps = 4 rollouts + a cut one (6 rows, 5 envs in the last)."""
    values = dict(
        num_envs=8,
        n_steps=8,
        n_epochs=2,
        minibatch_size=32,
        hidden=(16, 16),
        eval_every=10**6,
        checkpoint_every=64,
    )
    return budget_config("smoke", steps, name, **{**values, **overrides})


def _layout(name: str) -> ActionLayout:
    d = load_deployments("SA1", "train")[0]
    return ActionLayout.from_config(competitor_config(name), d.m, d.params)


# ------------------------------------------------------------------------------------ GAE
def test_gae_matches_a_hand_computation() -> None:
    """gamma 0.9, lambda 0.8 (gamma * lambda = 0.72). Env 0 runs through; env 1 terminates at t = 0,
    and its next episode is truncated at t = 1 (bootstrap 2.0); env 2 stops before the last row (a cut
    bootstrapped from V at t = 2, its slot there invalid)."""
    buf = RolloutBuffer(3, 3, 1, _layout("HPPO"), torch.device("cpu"))
    buf.used = 3
    buf.reward[:] = torch.tensor([[1.0, 1.0, 1.0], [0.0, 0.0, 1.0], [2.0, 0.5, 0.0]])
    buf.value[:] = torch.tensor([[0.5, 0.2, 0.1], [0.4, 0.1, 0.2], [0.3, 0.6, 0.3]])
    buf.last_value[:] = torch.tensor([1.0, 0.7, 9.0])
    buf.terminated[0, 1] = True
    buf.truncated[1, 1] = True
    buf.bootstrap[1, 1] = 2.0
    buf.ended[0, 1] = buf.ended[1, 1] = True
    buf.ended[1, 2] = buf.ended[2, 2] = True  # env 2's cut, and its invalid last slot
    buf.valid[:] = True
    buf.valid[2, 2] = False
    flat = buf.flat(0.9, 0.8)
    # by hand: delta = r + 0.9 * V(next) * (not terminated) - V; A = delta + 0.72 * A(next) within an episode
    env0 = [0.86 + 0.72 * (-0.13 + 0.72 * 2.6), -0.13 + 0.72 * 2.6, 2.6]  # V(next) 0.4, 0.3, last 1.0
    env1 = [1.0 - 0.2, 0.9 * 2.0 - 0.1, 0.5 + 0.9 * 0.7 - 0.6]  # terminated; truncated (bootstrap); last
    env2 = [1.08 + 0.72 * 1.07, 1.0 + 0.9 * 0.3 - 0.2]  # cut at t = 1, bootstrapped from V 0.3 at t = 2
    expected = [env0[0], env1[0], env2[0], env0[1], env1[1], env2[1], env0[2], env1[2]]  # row-major, valid
    assert flat["advantage"].tolist() == pytest.approx(expected, abs=1e-6)
    values = [0.5, 0.2, 0.1, 0.4, 0.1, 0.2, 0.3, 0.6]
    assert flat["returns"].tolist() == pytest.approx([a + v for a, v in zip(expected, values)], abs=1e-6)
    # the bare function: one episode without ends, gamma = lambda = 1 -> reward-to-go minus V
    adv, ret = gae(
        torch.tensor([[1.0], [2.0]]),
        torch.tensor([[0.0], [0.0]]),
        torch.tensor([[0.0], [3.0]]),
        torch.zeros(2, 1, dtype=torch.bool),
        torch.zeros(2, 1, dtype=torch.bool),
        1.0,
        1.0,
    )
    assert adv.squeeze(1).tolist() == [6.0, 5.0] and ret.squeeze(1).tolist() == [6.0, 5.0]


# ------------------------------------------------------------------------------------ actions
@pytest.mark.parametrize("name", NAMES)
def test_sampled_and_greedy_actions_respect_masks_and_time_ranges(name: str) -> None:
    layout = _layout(name)
    m, b = layout.m, 600
    agent = PPOAgent(78, layout, competitor_config(name, hidden=(16, 16)), torch.Generator().manual_seed(0))
    rng = np.random.default_rng(0)
    mask = rng.random((b, 2 * m)) < 0.3
    mask[np.arange(b), rng.integers(2 * m, size=b)] = True  # at least one allowed joint action
    obs = rng.normal(size=(b, 78)).astype(np.float32)
    s = agent.sample(obs, mask, rng)
    a_dis, times = layout.to_env(s["k_np"], s["u_np"])
    assert mask[np.arange(b), a_dis].all(), "a sampled joint action is masked"
    observe = a_dis >= m
    if layout.hybrid:
        assert ((s["u_np"] > 0) & (s["u_np"] < 1)).all()
        assert ((times[observe] >= 4.0) & (times[observe] <= 8.0)).all()
        assert ((times[~observe] >= 0.0) & (times[~observe] <= 10.0)).all()
        assert np.unique(np.round(times[observe], 3)).size > 10  # a continuous time, not a few values
    else:
        assert set(np.unique(times).tolist()) <= {4.0, 6.0, 8.0}
        assert s["u"] is None
    assert torch.isfinite(s["logp_k"]).all() and torch.isfinite(s["value"]).all()
    g_dis, g_times = agent.greedy(obs, mask)
    assert mask[np.arange(b), g_dis].all(), "a greedy joint action is masked"
    assert ((g_times >= 0.0) & (g_times <= 10.0)).all()


@pytest.mark.parametrize("name", NAMES)
def test_a_rollout_stores_only_allowed_actions(name: str, tmp_path) -> None:
    run = PPORun(name, "SA1", tiny(name), 0, tmp_path)
    run.collector.start(0)
    taken, stats = run.collector.collect(run.buffer, 8, 8, run.gens.numpy)
    assert taken == 64 and run.buffer.valid.all()
    chosen = run.buffer.mask.gather(2, run.buffer.k[:, :, None]).squeeze(2)
    assert chosen.all(), "a stored choice is outside its stored mask"
    assert stats.returns, "no episode ended in 64 steps of SA1"


# ------------------------------------------------------------------------------------ budget
@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("steps", [301, 200])
def test_the_run_takes_exactly_the_budget(name: str, steps: int, tmp_path, monkeypatch) -> None:
    counted = []
    original = JointVectorEnv.step

    def step(self, actions):
        counted.append(self.num_envs)
        return original(self, actions)

    monkeypatch.setattr(JointVectorEnv, "step", step)
    run = PPORun(name, "SA1", tiny(name, steps), 0, tmp_path)
    run.train()
    assert sum(counted) == steps == run.counters["steps"]
    if steps == 301:
        assert counted[-1] == 5  # the cut last row: 301 = 4 x 64 + 5 x 8 + 5


# ------------------------------------------------------------------------------------ resume
def _csv(path: pathlib.Path) -> list[list[str]]:
    return [r for r in csv.reader(open(path)) if r[1] != "charts/steps_per_second"]


def _same(a, b) -> bool:
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b)
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


@pytest.mark.parametrize("name", NAMES)
def test_resume_repeats_the_uninterrupted_run(name: str, tmp_path, monkeypatch) -> None:
    cfg = tiny(name)
    PPORun(name, "SA1", cfg, 3, tmp_path / "a").train()
    calls = []
    original = PPORun.checkpoint

    def interrupted(self) -> None:
        original(self)
        calls.append(self.counters["steps"])
        if len(calls) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(PPORun, "checkpoint", interrupted)
    with pytest.raises(KeyboardInterrupt):
        PPORun(name, "SA1", cfg, 3, tmp_path / "b").train()
    monkeypatch.setattr(PPORun, "checkpoint", original)
    from baselines.common.checkpoint import load_checkpoint

    mid = load_checkpoint(tmp_path / "b" / "checkpoint.pt", (RUN_KIND,))
    assert mid["counters"]["steps"] == 128 and mid["collector"]["ep_length"].any()  # episodes in progress
    torch.manual_seed(999)  # nothing of the global RNG is used
    np.random.seed(999)
    PPORun(name, "SA1", cfg, 3, tmp_path / "b").train(resume=True)
    for file, kind in (("final.pt", POLICY_KIND), ("policy.pt", POLICY_KIND), ("checkpoint.pt", RUN_KIND)):
        a, b = (load_checkpoint(tmp_path / d / file, (kind,)) for d in "ab")
        assert _same(a, b), file
    assert _csv(tmp_path / "a" / "metrics.csv") == _csv(tmp_path / "b" / "metrics.csv")


def test_same_seed_same_run_and_another_seed_another(tmp_path) -> None:
    cfg = tiny("HPPO", 200)
    finals = []
    for d, seed in (("a", 1), ("b", 1), ("c", 2)):
        PPORun("HPPO", "SA1", cfg, seed, tmp_path / d).train()
        finals.append(torch.load(tmp_path / d / "final.pt", weights_only=True)["actor"])
    assert _same(finals[0], finals[1])
    assert not _same(finals[0], finals[2])


def test_a_finished_run_needs_resume_and_a_mismatched_one_is_refused(tmp_path) -> None:
    from drone_charger_marl.errors import CheckpointError

    PPORun("HPPO", "SA1", tiny("HPPO", 100), 0, tmp_path).train()
    with pytest.raises(ConfigError, match="resume"):
        PPORun("HPPO", "SA1", tiny("HPPO", 100), 0, tmp_path).train()
    with pytest.raises(CheckpointError, match="config"):
        PPORun("HPPO", "SA1", tiny("HPPO", 100, lr=1e-3), 0, tmp_path).train(resume=True)


# ------------------------------------------------------------------------------------ env state
def test_vector_env_state_round_trip_continues_exactly() -> None:
    """``JointVectorEnv.state_dict``: a fresh env loaded with it (all envs, or a subset into a smaller
    env) continues exactly as the original, episodes in progress and deployment draws included."""
    rng = np.random.default_rng(1)
    env = JointVectorEnv(num_envs=6, scenario="SA1", reward="sparse")
    env.reset(seed=4)

    def act(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = np.array([rng.choice(np.flatnonzero(row)) if row.any() else 0 for row in mask])
        return a, rng.uniform(0, 10, (len(a), 1))

    for _ in range(17):
        env.step(act(env.action_masks()))
    full, part = (
        JointVectorEnv(num_envs=6, scenario="SA1", reward="sparse"),
        JointVectorEnv(num_envs=2, scenario="SA1", reward="sparse"),
    )
    full.load_state_dict(env.state_dict())
    part.load_state_dict(env.state_dict([4, 1]))
    assert np.array_equal(full.sim.obs, env.sim.obs) and np.array_equal(part.sim.obs, env.sim.obs[[4, 1]])
    for _ in range(40):
        actions = act(env.action_masks())
        out = env.step(actions)
        out_full = full.step(actions)
        out_part = part.step((actions[0][[4, 1]], actions[1][[4, 1]]))
        for x, y, z in zip(out[:4], out_full[:4], out_part[:4]):
            assert np.array_equal(x, y) and np.array_equal(x[[4, 1]], z)
        assert np.array_equal(out[4]["action_mask"], out_full[4]["action_mask"])
    with pytest.raises(ConfigError, match="does not fit"):
        JointVectorEnv(num_envs=3, scenario="SA1").load_state_dict(env.state_dict())


# ------------------------------------------------------------------------------------ policies
@pytest.mark.parametrize("name", NAMES)
def test_the_policy_plays_verifiable_observation_only_episodes(name: str, tmp_path) -> None:
    comp = get_competitor(name)
    assert comp.version == "2.0" and comp.knowledge == "none"
    path = PPORun(name, "SA1", tiny(name, 200), 0, tmp_path).train()
    policy = comp.make_policy("SA1", str(path))
    for d in load_deployments("SA1", "test")[:2]:
        rec = run_episode(policy, d, seed=0, observation_only=True)  # reads no env state
        assert rec.stages
        replayed = replay_stages(d, rec.stages)
        for key, value in rec.metrics.items():
            if isinstance(value, float):
                assert math.isclose(replayed[key], value, rel_tol=1e-9, abs_tol=1e-12), key
            else:
                assert replayed[key] == value, key
        assert run_episode(comp.make_policy("SA1", str(path)), d, seed=0).stages == rec.stages
    other = "PPO-Mask" if name == "HPPO" else "HPPO"
    from drone_charger_marl.errors import CheckpointError

    with pytest.raises(CheckpointError, match=f"expected {other}"):
        get_competitor(other).make_policy("SA1", str(path))


def test_config_refusals() -> None:
    with pytest.raises(ConfigError, match="HPPO is defined by"):
        budget_config("cpu", 40_000, "HPPO", actions="discrete")
    with pytest.raises(ConfigError, match="actions"):
        PPOConfig(actions="box")
    with pytest.raises(ConfigError, match="reward_scale"):
        PPOConfig(reward_scale=0)
    cfg = budget_config("paper", 8_000_000, "PPO-Mask")
    assert (cfg.actions, cfg.num_envs, cfg.n_steps, cfg.minibatch_size, cfg.reward) == (
        "discrete",
        256,
        64,
        4096,
        "sparse",
    )


def test_a_deleted_field_in_a_saved_config_is_read_at_its_one_value_and_refused_otherwise() -> None:
    """``time_params``, ``use_masks``, ``norm_obs`` and ``norm_adv`` were deleted (no registered
    competitor used ``"action"`` or ``False``): the policy files written before, which all say
    ``"type"`` and ``True``, still load; another value is refused, naming it."""
    saved = budget_config("cpu", 40_000, "HPPO").to_dict() | {"time_params": "type", "use_masks": True}
    saved |= {"norm_obs": True, "norm_adv": True}
    assert PPOConfig.from_dict(saved) == budget_config("cpu", 40_000, "HPPO")
    with pytest.raises(ConfigError, match=r"time_params \('action'\) was deleted"):
        PPOConfig.from_dict(saved | {"time_params": "action"})
    with pytest.raises(ConfigError, match=r"use_masks \(False\) was deleted"):
        PPOConfig.from_dict(saved | {"use_masks": False})
    shipped = get_competitor("HPPO").reference_checkpoint("SA1")
    assert load_checkpoint(shipped, (POLICY_KIND,))["config"]["time_params"] == "type"
    assert get_competitor("HPPO").make_policy("SA1", shipped) is not None


# ------------------------------------------------------------------------------------ env options
TODAY = {
    "shared": {
        "times": (4.0, 6.0, 8.0), "hidden": (128, 128),
        "lr": 0.0003, "gamma": 0.999, "gae_lambda": 0.95, "clip": 0.2, "ent_coef": 0.01, "vf_coef": 0.5,
        "max_grad_norm": 0.5, "reward": "sparse", "reward_scale": 1000.0,
        "eval_deployments": 20,
    },
    "cpu": {"num_envs": 32, "n_steps": 16, "n_epochs": 10, "minibatch_size": 256, "total_steps": 40_000,
            "eval_every": 5_000, "checkpoint_every": 10_000},
    "paper": {"num_envs": 256, "n_steps": 64, "n_epochs": 4, "minibatch_size": 4096, "total_steps": 8_000_000,
              "eval_every": 100_000, "checkpoint_every": 500_000},
}  # fmt: skip
"""HPPO's and PPO-Mask's ``cpu`` and ``paper`` configs before the env options existed (main at
7ecb25d): the cells and paper runs in progress use these, so the options must not change them."""


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("budget", ["cpu", "paper"])
def test_the_defaults_of_hppo_and_ppo_mask_are_todays(name: str, budget: str) -> None:
    cfg = budget_config(budget, TODAY[budget]["total_steps"], name).to_dict()
    want = {**TODAY["shared"], **TODAY[budget], "actions": "hybrid" if name == "HPPO" else "discrete"}
    assert {k: cfg[k] for k in want} == want
    options = {
        "rate_init": 0.0,
        "rate_step": 1.0,
        "observation": "spec",
        "train_distribution": "split",
        "generator_deployments": 4000,
    }
    assert {k: cfg[k] for k in options} == options  # the options' defaults change nothing


def test_option_fields_and_the_rate_rewards_scale() -> None:
    cfg = budget_config("smoke", 2000, "HPPO", reward="rate", observation="relative")
    assert (cfg.reward, cfg.observation, cfg.reward_scale) == ("rate", "relative", 1.0)
    assert budget_config("smoke", 2000, "HPPO", reward="rate", reward_scale=5.0).reward_scale == 5.0
    assert competitor_config("PPO-Mask", reward="rate").reward_scale == 1.0
    assert budget_config("smoke", 2000, "HPPO", reward="paper").reward_scale == 1000.0
    for field, value, match in (
        ("reward", "dense", r"reward \('dense'\) must be one of \['paper', 'sparse', 'rate'\]"),
        ("observation", "polar", r"observation \('polar'\) must be one of \['spec', 'relative'\]"),
        (
            "train_distribution",
            "test",
            r"train_distribution \('test'\) must be one of \['split', 'generator'\]",
        ),
        ("rate_init", -0.1, r"rate_init \(-0.1\) must be a finite number >= 0"),
        ("rate_step", 0.0, r"rate_step \(0.0\) must be in \(0, 1\]"),
        ("generator_deployments", 0, r"generator_deployments \(0\) must be a positive integer"),
    ):
        with pytest.raises(ConfigError, match=match):
            PPOConfig(**{field: value})


def _options(**extra):
    return dict(
        reward="rate",
        observation="relative",
        train_distribution="generator",
        generator_deployments=40,
        **extra,
    )


def test_a_rate_run_updates_rho_dinkelbachs_way(tmp_path) -> None:
    """rate_step 1: after every rollout in which episodes ended, rho is their mean objective (logged
    beside it); the vector env steps with it; the run trains on generator deployments and evaluates
    on the held-out train ones, on the relative observation."""
    cfg = tiny("HPPO", 400, **_options())
    run = PPORun("HPPO", "SA1", cfg, 0, tmp_path)
    assert run.venv.observation == "relative" and run.obs_dim == 16 + 50 + 12 + 3 + 12
    assert run.venv.deployments[0].id == "SA1/generator/0000000" and len(run.venv.deployments) == 40
    assert [d.id for d in run.eval_deps] == [f"SA1/train/{k:03d}" for k in range(97, 100)]
    seen = []
    original = PPORun.update_rate

    def spy(self, objectives):
        rho = original(self, objectives)
        assert self.venv.rate == rho
        seen.append((rho, float(np.concatenate(objectives).mean()) if objectives else None))
        return rho

    PPORun.update_rate = spy
    try:
        run.train()
    finally:
        PPORun.update_rate = original
    assert len(seen) == 7 and all(rho == mean for rho, mean in seen if mean is not None)
    assert any(rho > 0 for rho, _ in seen), "no episode of 400 steps on SA1 succeeded"
    rows = {(r[0], r[1]): float(r[2]) for r in csv.reader(open(tmp_path / "metrics.csv")) if r[0] != "step"}
    logged = [(s, v) for (s, k), v in rows.items() if k == "charts/rate"]
    assert [v for _, v in logged] == [rho for rho, _ in seen]
    assert all(rows[(s, "charts/objective")] == v for s, v in logged if (s, "charts/objective") in rows)


def test_resume_repeats_a_run_with_the_options(tmp_path, monkeypatch) -> None:
    """rho and the rate reward's per-episode sums are part of the checkpoint: an interrupted run with
    the options resumes exactly."""
    cfg = tiny("HPPO", **_options())
    PPORun("HPPO", "SA1", cfg, 5, tmp_path / "a").train()
    calls = []
    original = PPORun.checkpoint

    def interrupted(self) -> None:
        original(self)
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(PPORun, "checkpoint", interrupted)
    with pytest.raises(KeyboardInterrupt):
        PPORun("HPPO", "SA1", cfg, 5, tmp_path / "b").train()
    monkeypatch.setattr(PPORun, "checkpoint", original)
    PPORun("HPPO", "SA1", cfg, 5, tmp_path / "b").train(resume=True)
    from baselines.common.checkpoint import load_checkpoint

    for file, kind in (("final.pt", POLICY_KIND), ("checkpoint.pt", RUN_KIND)):
        a, b = (load_checkpoint(tmp_path / d / file, (kind,)) for d in "ab")
        assert _same(a, b), file
    assert load_checkpoint(tmp_path / "a" / "checkpoint.pt", (RUN_KIND,))["counters"]["rate"] > 0


def test_a_checkpoint_from_before_the_options_resumes(tmp_path) -> None:
    """A run checkpoint whose config lacks the new fields (written before they existed) is the same
    config, so it resumes; a real difference is still refused."""
    from baselines.common.checkpoint import load_checkpoint, save_checkpoint
    from drone_charger_marl.errors import CheckpointError

    cfg = tiny("HPPO", 200)
    PPORun("HPPO", "SA1", tiny("HPPO", 100), 0, tmp_path).train()
    path = tmp_path / "checkpoint.pt"
    saved = load_checkpoint(path, (RUN_KIND,))
    for field in ("observation", "train_distribution", "generator_deployments", "rate_init", "rate_step"):
        del saved["config"][field]
    saved["config"]["total_steps"] = 200
    del saved["collector"]["env"]["sim"]["paid"]
    save_checkpoint(path, RUN_KIND, saved)
    PPORun("HPPO", "SA1", cfg, 0, tmp_path).train(resume=True)
    assert load_checkpoint(path, (RUN_KIND,))["counters"]["steps"] == 200
    with pytest.raises(CheckpointError, match="config"):
        PPORun("HPPO", "SA1", tiny("HPPO", 200, observation="relative"), 0, tmp_path).train(resume=True)


def test_dcmarl_train_with_the_options_and_a_submission_that_records_them(tmp_path, capsys) -> None:
    """``dcmarl train HPPO --set reward=rate --set observation=relative --set train_distribution=generator``,
    then ``evaluate``: the policy plays on the relative observation, observation-only, and the
    submission's top-level ``env`` / ``train_distribution`` say what it was trained with; the
    referee accepts it. A default run records ``{"reward": "sparse"}`` and ``split``."""
    from drone_charger_marl.options import training_record
    from leaderboard.cli import main
    from leaderboard.evaluation import evaluate
    from leaderboard.verify import verify_submission

    sets = ["reward=rate", "observation=relative", "train_distribution=generator", "generator_deployments=30"]
    argv = [
        "train",
        "HPPO",
        "--scenario",
        "SA1",
        "--budget",
        "smoke",
        "--out",
        str(tmp_path / "run"),
        "--no-progress",
    ]
    assert main(argv + [x for s in sets for x in ("--set", s)]) == 0
    policy_path = str(tmp_path / "run" / "policy.pt")
    comp = get_competitor("HPPO")
    assert training_record(comp.make_policy("SA1", policy_path)) == {
        "env": {"reward": "rate", "observation": "relative"},
        "train_distribution": "generator",
    }
    # generator_deployments=30 (for speed) is a change of HPPO's config, so the run is not HPPO at
    # `smoke` (docs/protocol.md, "Registered configs"); the env options alone are not
    only = r"HPPO 2\.0's config at budget 'smoke': generator_deployments=30 \(registered: 4000\); "
    with pytest.raises(ConfigError, match=only):
        evaluate(comp, ["SA1"], checkpoint=policy_path, budget="smoke", progress=False)
    sub = evaluate(comp, ["SA1"], checkpoint=policy_path, budget=None, progress=False)
    assert (
        sub["env"] == {"reward": "rate", "observation": "relative"}
        and sub["train_distribution"] == "generator"
    )
    assert verify_submission(sub).episodes
    default = PPORun("PPO-Mask", "SA1", tiny("PPO-Mask", 100), 0, tmp_path / "default").train()
    sub = evaluate(get_competitor("PPO-Mask"), ["SA1"], checkpoint=str(default), budget=None, progress=False)
    assert (sub["env"], sub["train_distribution"]) == ({"reward": "sparse"}, "split")
    from drone_charger_marl.env import DroneChargerParallelEnv

    d = load_deployments("SA1", "test")[0]
    with pytest.raises(ConfigError, match="observation"):
        run_episode(comp.make_policy("SA1", policy_path), d, env=DroneChargerParallelEnv(deployment=d))
