"""The learner-side rate reward (Dinkelbach's u - lam t per stage, lam = GRD's objective)."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.common.checkpoint import load_checkpoint
from baselines.common.logger import RunLogger
from baselines.common.loop import LoopConfig, OffPolicyLoop
from baselines.common.rate_reward import FAILURE_COST, grd_objective, reference_rate
from baselines.common.replay import ReplayBuffer
from baselines.common.seeding import make_generators
from baselines.grd import grd_decision, grd_stage
from baselines.grd_ed import early_dispatch_decision
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import JointEnv, stage_as_joint
from drone_charger_marl.simulator import Simulator
from drone_charger_marl.standard_set import load_deployments
from hadmc.config import HaDMCConfig, budget_config
from hadmc.trainer import RUN_KIND, train_hadmc


class _Scheduler:
    """A scheduler's moves on the loop's own env (it reads the env's state), as joint actions."""

    def __init__(self, env: JointEnv, decide) -> None:
        self.env, self.decide = env, decide

    def explore(self, obs, mask):
        a_dis, time = stage_as_joint(*grd_stage(self.env.sim, self.decide(self.env.sim)), self.env.m)
        return (a_dis, np.array([time], dtype=np.float32)), np.zeros(2, np.float32)

    def greedy(self, obs, mask):
        return self.explore(obs, mask)[0]

    def update(self, replay):
        return {}


class _Staller(_Scheduler):
    """Charges at c3 at every stage until the episode is truncated."""

    def explore(self, obs, mask):
        return (3, np.array([10.0], dtype=np.float32)), np.zeros(2, np.float32)


def _stored(tmp_path, env: JointEnv, agent, steps: int, **options) -> ReplayBuffer:
    replay = ReplayBuffer(500, int(env.observation_space.shape[0]), 2)
    cfg = LoopConfig(steps, 10_000, 10_000, 10_000, **options)
    logger = RunLogger(tmp_path)
    loop = OffPolicyLoop(
        env, agent, replay, cfg, make_generators(0), logger, env.parallel.deployments[:1], print, print, 0
    )
    loop.run(progress=False)
    logger.close()
    return replay


def _stages(deployment, decide) -> list[tuple[float, float]]:
    """(utility gained, time taken) per stage of a scheduler's episode, from a simulator of its own."""
    sim, out = Simulator(deployment), []
    while not sim.finished:
        u, t = sim.utility, sim.t_d
        sim.step(*grd_stage(sim, decide(sim)))
        out.append((sim.utility - u, sim.t_d - t))
    assert sim.success
    return out


@pytest.mark.parametrize("scenario", ["SA1", "SR3"])
def test_grd_earns_nothing_against_itself_and_grd_ed_earns_its_margin(tmp_path, scenario) -> None:
    dep = load_deployments(scenario, "train")[0]
    lam = grd_objective(dep)
    assert lam > 0 and reference_rate("GRD", dep) == lam
    for name, decide in (("GRD", grd_decision), ("GRD-ED", early_dispatch_decision)):
        stages = _stages(dep, decide)
        env = JointEnv(deployments=[dep], reward="sparse")
        replay = _stored(tmp_path / name, env, _Scheduler(env, decide), len(stages), rate_reference="GRD")
        k = len(replay)
        expected = np.array([du - lam * dt for du, dt in stages])
        assert k == len(stages) and replay.done[k - 1, 0] == 1.0
        assert np.allclose(replay.reward[:k, 0], expected, rtol=1e-5, atol=1e-7)
        utility, clock = sum(du for du, _ in stages), sum(dt for _, dt in stages)
        assert replay.reward[:k, 0].sum() == pytest.approx(utility - lam * clock, abs=1e-5)
        if name == "GRD":  # u - lam t = 0 for the schedule lam is read from
            assert abs(replay.reward[:k, 0].sum()) < 1e-5
        else:  # GRD-ED beats GRD here, so its return is positive: (its ratio - lam) t
            assert utility / clock > lam and replay.reward[:k, 0].sum() > 1e-4


def test_a_truncation_stored_as_failure_costs_the_utility_and_the_failure_cost(tmp_path) -> None:
    dep = load_deployments("SA1", "train")[0]
    env = JointEnv(deployments=[dep], reward="sparse")
    limit = 3 * (env.n + 1)
    replay = _stored(
        tmp_path,
        env,
        _Staller(env, None),
        limit,
        rate_reference="GRD",
        truncation_as_failure=True,
        reward_scale=10.0,
    )
    assert len(replay) == limit and replay.done[limit - 1, 0] == 1.0
    sim = Simulator(dep)  # the same episode on a simulator of its own (the loop has reset its env)
    while not sim.finished:
        sim.step(0, 0.0, 3, 10.0)
    lam, clock = grd_objective(dep), sim.t_d
    assert sim.truncated and sim.stage == limit and clock > 0
    assert replay.reward[:limit, 0].sum() == pytest.approx(10.0 * (-lam * clock - FAILURE_COST), rel=1e-5)


def test_rate_reference_is_checked() -> None:
    assert HaDMCConfig().rate_reference == "" and LoopConfig(10, 1, 1, 1).rate_reference == ""
    for bad in ("grd", "GRD-ED", None, 1, ["GRD"]):
        with pytest.raises(ConfigError, match="rate_reference"):
            HaDMCConfig(rate_reference=bad)
        with pytest.raises(ConfigError, match="rate_reference"):
            LoopConfig(10, 1, 1, 1, rate_reference=bad)
    with pytest.raises(ConfigError, match="potential_shaping"):
        HaDMCConfig(rate_reference="GRD", potential_shaping=True)


def test_hadmc_training_stores_the_rate_reward(tmp_path) -> None:
    stored = {}
    for rate in ("", "GRD"):
        cfg = budget_config("smoke", 300, reward="sparse", rate_reference=rate)
        train_hadmc("SA1", cfg, 0, tmp_path / (rate or "off"), device="cpu", progress=False)
        replay = load_checkpoint(tmp_path / (rate or "off") / "checkpoint.pt", (RUN_KIND,))["replay"]
        stored[rate] = (replay["reward"][:, 0].numpy(), replay["done"][:, 0].numpy())
    reward, done = stored[""]
    assert np.all(reward[done == 0] == 0.0)  # the sparse reward pays only at the end
    reward, done = stored["GRD"]  # a stage pays its utility less its time (0 only if it took none)
    assert np.count_nonzero(reward[done == 0]) > 0.5 * np.sum(done == 0)
    assert (reward < 0).any() and reward.max() <= 1.0
