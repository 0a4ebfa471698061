"""The speed-ups that must leave a run's numbers as they were: the feature replay, the single-state
features memo and training on several threads (``NarrowLinear``)."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import torch
from torch import nn

from baselines.common import networks
from baselines.common.device import set_torch_threads
from baselines.common.networks import NarrowLinear, linear
from baselines.common.replay import ReplayBuffer
from baselines.common.seeding import make_generators
from drone_charger_marl.errors import ConfigError
from hadmc.agent import build_for_scenario, exploring_transitions
from hadmc.config import CPU_RECIPE, budget_config
from hadmc.feature_replay import FeatureReplayBuffer
from hadmc.features import DecisionFeatures
from hadmc.trainer import train_hadmc

FEATURES = {"decision_features": True, "lookahead_features": True, "canonical_order": True}


@pytest.fixture(autouse=True)
def _one_thread():
    yield
    torch.set_num_threads(1)


def _explored(scenario: str, steps: int, **options):  # noqa: ANN202
    """An agent with ``options`` and ``steps`` of its exploring transitions, as (agent, transitions)."""
    cfg = budget_config("smoke", 1_000, **options)
    setup = build_for_scenario(cfg, scenario, make_generators(0), torch.device("cpu"))
    return setup.agent, exploring_transitions(setup.agent, setup.env, steps)


def _filled(buffer: ReplayBuffer, transitions) -> ReplayBuffer:  # noqa: ANN001
    for t in transitions:
        buffer.add(*t)
    return buffer


@pytest.mark.parametrize("scenario", ["SA1", "SR3"])
def test_feature_replay_serves_the_features_an_update_would_compute(scenario: str) -> None:
    agent, transitions = _explored(scenario, 150, **FEATURES)
    features = agent.td3.critic.features
    replay = agent.new_replay(100)  # smaller than the transitions: the ring wraps
    plain = ReplayBuffer(100, agent.obs_dim, agent.latent_dim)
    assert isinstance(replay, FeatureReplayBuffer)
    _filled(replay, transitions), _filled(plain, transitions)
    ours = replay.sample(64, np.random.default_rng(1), torch.device("cpu"))
    theirs = plain.sample(64, np.random.default_rng(1), torch.device("cpu"))
    for name in ("obs", "next_obs"):  # the same bits as the features of the batch in one go
        assert torch.equal(ours[name], features(theirs[name]))
    for name in ("action", "reward", "done"):
        assert torch.equal(ours[name], theirs[name])
    # what a network does with the served rows: takes them as they are
    assert features(ours["obs"]) is ours["obs"]


def test_feature_replay_checkpoints_hold_raw_states_and_load_either_kind() -> None:
    agent, transitions = _explored("SA1", 80, **FEATURES)
    replay = _filled(agent.new_replay(200), transitions)
    state = replay.state_dict()
    plain = ReplayBuffer(200, agent.obs_dim, agent.latent_dim)
    assert set(state) == set(_filled(plain, transitions).state_dict())  # the plain buffer's format
    assert state["obs"].shape[1] == agent.obs_dim
    for source in (state, plain.state_dict()):  # its own, and a run saved before it existed
        loaded = agent.new_replay(200)
        loaded.load_state_dict(source)
        assert np.array_equal(loaded.obs_features[:80], replay.obs_features[:80])
        assert np.array_equal(loaded.next_obs_features[:80], replay.next_obs_features[:80])


def test_agents_without_features_keep_the_plain_replay_and_mixed_batches_concatenate() -> None:
    agent, _ = _explored("SA1", 10)
    assert type(agent.new_replay(10)) is ReplayBuffer
    agent, transitions = _explored("SA1", 300, **FEATURES)
    plain = _filled(ReplayBuffer(300, agent.obs_dim, agent.latent_dim), transitions)
    agent.demonstrations = _filled(agent.new_replay(300), transitions)
    assert "losses/critic" in agent.update(plain)  # a plain batch is turned into features first


def test_decision_features_refuse_a_width_that_is_neither_states_nor_features() -> None:
    agent, transitions = _explored("SA1", 3, **FEATURES)
    features: DecisionFeatures = agent.td3.critic.features
    obs = np.stack([t[0] for t in transitions])
    assert np.array_equal(features.of_state(obs[1]), features.of_states(obs)[1])
    assert np.array_equal(features.of_state(obs[1]), features.of_state(obs[1]))  # from the memo
    with pytest.raises(ValueError, match=f"DecisionFeatures takes states \\({features.obs_dim}\\)"):
        features(torch.zeros(2, features.obs_dim + 1))


@pytest.mark.parametrize("out_dim", [1, 5, 6, 7, 9, 11, 14, 16])
def test_narrow_linear_has_linears_gradients_on_any_thread_count(out_dim: int) -> None:
    grads = []
    for cls, threads in ((nn.Linear, 1), (NarrowLinear, 1), (NarrowLinear, 2)):
        set_torch_threads(threads)
        torch.manual_seed(0)
        layer = cls(256, out_dim)
        x = torch.randn(256, 256, requires_grad=True)
        y = layer(x)
        y.backward(torch.randn(256, out_dim))
        grads.append([y.detach(), x.grad, layer.weight.grad, layer.bias.grad])
    for other in grads[1:]:
        assert all(torch.equal(a, b) for a, b in zip(grads[0], other, strict=True))
    assert isinstance(linear(8, out_dim), NarrowLinear) and type(linear(8, 64)) is nn.Linear


@pytest.mark.parametrize("threads", [0, -1, True, 1.5, "2"])
def test_set_torch_threads_refuses_what_is_not_a_positive_integer(threads) -> None:  # noqa: ANN001
    with pytest.raises(ConfigError, match=r"threads \(.*\) must be a positive integer"):
        set_torch_threads(threads)


def _run(tmp_path, name: str, threads: int, narrow: int, monkeypatch, variant: str = "full") -> dict:  # noqa: ANN001
    """A short run at the cpu budget's network and batch sizes (HaDMC's: with its cpu recipe)."""
    monkeypatch.setattr(networks, "NARROW", narrow)
    cfg = budget_config(
        "cpu",
        600,
        variant,
        pretrain_steps=20,
        pretrain_buffer_size=2_000,
        eval_every=300,
        checkpoint_every=300,
    )
    assert all(getattr(cfg, k) == v for k, v in CPU_RECIPE.items()) == (variant == "full")
    out = tmp_path / name
    train_hadmc("SA1", cfg, 0, out, device="cpu", progress=False, threads=threads)
    state = torch.load(out / "policy_last.pt", weights_only=True)
    rows = [r for r in csv.reader(open(out / "metrics.csv")) if "steps_per_second" not in r[1]]
    nets = ("actor", "critic", "decoder") if "critic" in state else ("actor", "decoder")
    return {**{n: state[n] for n in nets}, "metrics": rows}


def _same(a: dict, b: dict) -> bool:
    nets = [n for n in a if n != "metrics"]
    tensors = all(torch.equal(a[n][k], b[n][k]) for n in nets for k in a[n])
    return tensors and a["metrics"] == b["metrics"]


def test_a_run_on_two_threads_repeats_the_one_thread_run_bit_for_bit(tmp_path, monkeypatch) -> None:
    one = _run(tmp_path, "one", 1, networks.NARROW, monkeypatch)
    assert _same(one, _run(tmp_path, "two", 2, networks.NARROW, monkeypatch))
    # the check can fail: with plain nn.Linear heads the two-thread run comes out different
    plain_one = _run(tmp_path, "plain-one", 1, 0, monkeypatch)
    assert _same(one, plain_one)  # NarrowLinear is linear's arithmetic on one thread
    assert not _same(one, _run(tmp_path, "plain-two", 2, 0, monkeypatch))


@pytest.mark.parametrize("variant", ["no_aae", "no_ml"])
def test_an_ablation_run_on_two_threads_repeats_the_one_thread_run(tmp_path, monkeypatch, variant) -> None:  # noqa: ANN001
    """The ablations train on the plain preset, with the AAE (no_ml) pre-trained and trained: what
    lets ``dcmarl train`` give them every core by default."""
    one = _run(tmp_path, "one", 1, networks.NARROW, monkeypatch, variant)
    assert len(one["metrics"]) > 100 and "decoder" in one
    assert _same(one, _run(tmp_path, "two", 2, networks.NARROW, monkeypatch, variant))
