"""The shared TD3 machinery under baselines/common (replay, TD3 update, checkpoints, logs, devices)."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

from baselines.common.checkpoint import load_checkpoint, save_checkpoint
from baselines.common.device import select_device
from baselines.common.logger import RunLogger
from baselines.common.networks import TwinCritic, kaiming_init, mlp
from baselines.common.replay import ReplayBuffer
from baselines.common.seeding import make_generators
from baselines.common.td3 import TD3, TD3Hyperparameters, soft_update
from drone_charger_marl.errors import CheckpointError, ConfigError

torch.set_num_threads(1)  # as in training: tiny networks are slower with threads on a shared 2-core machine


def test_replay_ring_buffer_overwrites_oldest_and_round_trips() -> None:
    buf = ReplayBuffer(3, obs_dim=2, action_dim=1)
    for i in range(5):
        buf.add(np.full(2, i), np.full(1, i), float(i), np.full(2, i + 1), i == 4)
    assert len(buf) == 3
    assert sorted(buf.reward[:, 0].tolist()) == [2.0, 3.0, 4.0]
    batch = buf.sample(64, np.random.default_rng(0), torch.device("cpu"))
    assert batch["obs"].shape == (64, 2) and batch["done"].shape == (64, 1)
    assert set(batch["reward"][:, 0].tolist()) <= {2.0, 3.0, 4.0}
    # next_obs stays aligned with obs in every sampled row
    assert torch.equal(batch["next_obs"], batch["obs"] + 1)
    other = ReplayBuffer(3, 2, 1)
    other.load_state_dict(buf.state_dict())
    assert np.array_equal(other.obs, buf.obs) and other.pos == buf.pos and len(other) == 3


@pytest.mark.parametrize("capacity", [0, -1, 2.5, True])
def test_replay_rejects_bad_capacity(capacity: object) -> None:
    with pytest.raises(ConfigError, match="capacity"):
        ReplayBuffer(capacity, 2, 1)  # type: ignore[arg-type]


def test_replay_refuses_a_checkpoint_of_another_shape() -> None:
    buf = ReplayBuffer(4, 2, 1)
    buf.add(np.zeros(2), np.zeros(1), 0.0, np.zeros(2), False)
    with pytest.raises(CheckpointError, match="capacity"):
        ReplayBuffer(5, 2, 1).load_state_dict(buf.state_dict())
    with pytest.raises(CheckpointError, match="shape"):
        ReplayBuffer(4, 3, 1).load_state_dict(buf.state_dict())


def test_checkpoint_round_trip_and_clear_errors(tmp_path) -> None:
    path = save_checkpoint(tmp_path / "c.pt", "test-kind", {"w": torch.arange(3.0), "n": 7, "s": "x"})
    data = load_checkpoint(path, ("test-kind",))
    assert torch.equal(data["w"], torch.arange(3.0)) and data["n"] == 7
    assert not list(tmp_path.glob(".*tmp*")), "the temporary file must be renamed away"
    with pytest.raises(CheckpointError, match="expected one of"):
        load_checkpoint(path, ("other-kind",))
    # a loaded checkpoint saved back under another kind carries the new tag, not the old one
    again = save_checkpoint(tmp_path / "again.pt", "other-kind", data)
    assert load_checkpoint(again, ("other-kind",))["n"] == 7
    with pytest.raises(CheckpointError, match="expected one of"):
        load_checkpoint(again, ("test-kind",))
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "missing.pt", ("test-kind",))
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"\x00garbage" * 100)
    with pytest.raises(CheckpointError, match="corrupt"):
        load_checkpoint(corrupt, ("test-kind",))
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(path.read_bytes()[:200])
    with pytest.raises(CheckpointError, match="corrupt"):
        load_checkpoint(truncated, ("test-kind",))
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {"w": torch.zeros(2)}}, foreign)
    with pytest.raises(CheckpointError, match="foreign"):
        load_checkpoint(foreign, ("test-kind",))


def test_checkpoint_refuses_pickled_objects(tmp_path) -> None:
    """weights_only=True: a checkpoint holding arbitrary Python objects is not executed."""
    evil = tmp_path / "evil.pt"
    torch.save({"format": "drone-charger-marl/checkpoint", "kind": "k", "obj": ConfigError("x")}, evil)
    with pytest.raises(CheckpointError, match="corrupt"):
        load_checkpoint(evil, ("k",))


def test_select_device() -> None:
    assert select_device("cpu") == torch.device("cpu")
    assert select_device("auto").type in ("cpu", "cuda")
    with pytest.raises(ConfigError, match="'tpu'"):
        select_device("tpu")
    if not torch.cuda.is_available():
        with pytest.raises(ConfigError, match="no CUDA"):
            select_device("cuda")


def test_logger_namespaces_and_resume_truncation(tmp_path) -> None:
    log = RunLogger(tmp_path)
    with pytest.raises(ConfigError, match="must start with"):
        log.log(1, {"loss": 1.0})
    log.log(10, {"charts/a": 1.0})
    log.log(20, {"losses/b": 2.0, "eval/c": 3.0})
    log.close()
    resumed = RunLogger(tmp_path, resume_step=10)
    resumed.log(15, {"charts/a": 4.0})
    resumed.close()
    rows = list(csv.reader(open(tmp_path / "metrics.csv")))
    assert rows == [["step", "key", "value"], ["10", "charts/a", "1.0"], ["15", "charts/a", "4.0"]]
    assert list((tmp_path / "tb").iterdir()), "TensorBoard events are written"


def test_generators_are_explicit_and_restorable() -> None:
    a, b = make_generators(3), make_generators(3)
    state = a.state_dict()
    x1, t1 = a.numpy.random(4), torch.rand(4, generator=a.torch)
    assert np.array_equal(x1, b.numpy.random(4)) and torch.equal(t1, torch.rand(4, generator=b.torch))
    a.load_state_dict(state)
    assert np.array_equal(a.numpy.random(4), x1) and torch.equal(torch.rand(4, generator=a.torch), t1)
    assert not np.array_equal(make_generators(4).numpy.random(4), x1)


def _td3(policy_delay: int, gamma: float = 0.9) -> TD3:
    gen = torch.Generator().manual_seed(0)
    actor = torch.nn.Sequential(mlp(3, 2, (16,)), torch.nn.Tanh())
    critic = TwinCritic(3, 2, (16,))
    kaiming_init(actor, gen)
    kaiming_init(critic, gen)
    hp = TD3Hyperparameters(1e-2, 1e-2, gamma, 0.5, policy_delay, 0.2, 0.5)
    return TD3(actor, critic, hp, gen, torch.device("cpu"))


def _batch(reward: float = 1.0, n: int = 32) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(1)
    return {
        "obs": torch.rand(n, 3, generator=g),
        "action": torch.rand(n, 2, generator=g) * 2 - 1,
        "reward": torch.full((n, 1), reward),
        "next_obs": torch.rand(n, 3, generator=g),
        "done": torch.zeros(n, 1),
    }


def test_td3_delays_actor_and_target_updates() -> None:
    td3 = _td3(policy_delay=3)
    actor0 = [p.clone() for p in td3.actor.parameters()]
    target0 = [p.clone() for p in td3.critic_target.parameters()]
    batch = _batch()
    for _ in range(2):
        out = td3.update(batch)
        assert all(torch.equal(a, b) for a, b in zip(actor0, td3.actor.parameters(), strict=True))
        assert all(torch.equal(a, b) for a, b in zip(target0, td3.critic_target.parameters(), strict=True))
        assert np.isnan(out["losses/actor"])
    out = td3.update(batch)
    assert not all(torch.equal(a, b) for a, b in zip(actor0, td3.actor.parameters(), strict=True))
    assert not all(torch.equal(a, b) for a, b in zip(target0, td3.critic_target.parameters(), strict=True))
    assert np.isfinite(out["losses/actor"])


def test_td3_critic_learns_the_terminal_reward() -> None:
    """With every transition terminal, Q must approach the reward (no bootstrap)."""
    td3 = _td3(policy_delay=2)
    batch = _batch(reward=2.5)
    batch["done"] = torch.ones(32, 1)
    for _ in range(1500):
        td3.update(batch)
    with torch.no_grad():
        q1, q2 = td3.critic(batch["obs"], batch["action"])
    assert float((q1 - 2.5).abs().max()) < 0.1 and float((q2 - 2.5).abs().max()) < 0.1


def test_soft_update_interpolates() -> None:
    a, b = torch.nn.Linear(2, 2), torch.nn.Linear(2, 2)
    expected = [0.75 * pa + 0.25 * pb for pa, pb in zip(a.parameters(), b.parameters(), strict=True)]
    soft_update(a, b, 0.25)
    assert all(torch.allclose(p, e) for p, e in zip(a.parameters(), expected, strict=True))


@pytest.mark.parametrize(
    ("field", "value"),
    [("gamma", 0.0), ("tau", 1.5), ("policy_delay", 0), ("target_noise", -1.0)],
)
def test_td3_hyperparameters_validated(field: str, value: float) -> None:
    kwargs = dict(
        actor_lr=1e-3,
        critic_lr=1e-3,
        gamma=0.99,
        tau=0.005,
        policy_delay=2,
        target_noise=0.2,
        target_noise_clip=0.5,
    )
    kwargs[field] = value
    with pytest.raises(ConfigError, match=field):
        TD3Hyperparameters(**kwargs)


def test_td3_actor_step_computes_no_critic_gradients_and_leaves_the_critic_trainable() -> None:
    td3 = _td3(policy_delay=1)
    seen: list[bool] = []
    critic_q1 = td3.critic.q1_value

    def q1_value(obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        seen.append(any(p.requires_grad for p in td3.critic.parameters()))
        return critic_q1(obs, action)

    td3.critic.q1_value = q1_value  # type: ignore[method-assign]
    td3.update(_batch())
    assert seen == [False]  # frozen while the actor's loss is built and backpropagated
    assert all(p.requires_grad for p in td3.critic.parameters())
    no_actor_step = _td3(policy_delay=2)
    no_actor_step.update(_batch())
    # the critic's gradients are its own step's: the actor step added none
    pairs = zip(td3.critic.parameters(), no_actor_step.critic.parameters(), strict=True)
    assert all(torch.equal(a.grad, b.grad) for a, b in pairs)
    assert all(p.grad is not None for p in td3.actor.parameters())
