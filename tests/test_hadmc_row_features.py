"""The row_features option (the critic reads the per-point features of the row z stands for) and
select_by_critic (acting greedily, the critic picks the row)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines.common.checkpoint import load_checkpoint, save_checkpoint
from baselines.common.evaluation import evaluate_objective
from baselines.common.seeding import make_generators
from drone_charger_marl.episodes import replay_stages, run_episode
from drone_charger_marl.errors import CheckpointError, ConfigError
from drone_charger_marl.joint import JointEnv
from drone_charger_marl.standard_set import load_deployments
from experiments.critic_selection import load_agent
from experiments.same_training import read_metrics
from hadmc.agent import build_features, build_for_scenario
from hadmc.config import HaDMCConfig, budget_config
from hadmc.decoder import table_rows
from hadmc.features import feature_size
from hadmc.networks import RowFeatureTwinCritic
from hadmc.policy import POLICY_KIND, HaDMCPolicy, save_policy, slim_policy_file
from hadmc.shield import Shield
from hadmc.trainer import RUN_KIND, train_hadmc

RECIPE = {
    "shield": True,
    "decision_features": True,
    "lookahead_features": True,
    "canonical_order": True,
    "table_code": "circle",
    "freeze_table": True,
}


def _observations(scenario: str, count: int) -> tuple[torch.Tensor, Shield, int]:
    """Start observations of ``count`` test deployments, their constants, and m."""
    deps = load_deployments(scenario, "test")[:count]
    env = JointEnv(deployments=deps)
    obs = [env.reset(options={"deployment": d})[0] for d in deps]
    return torch.as_tensor(np.stack(obs)), Shield.from_params(env.m, deps[0].params), env.m


def _critic(scenario: str, temperature: float = 0.02) -> tuple[RowFeatureTwinCritic, torch.Tensor, int]:
    obs, shield, m = _observations(scenario, 4)
    cfg = HaDMCConfig(**RECIPE, row_features=True)
    features = build_features(cfg, obs.shape[1], shield)
    codes = torch.tanh(table_rows("circle", 2 * m, cfg.kappa1))
    return RowFeatureTwinCritic(features, codes, cfg.kappa1 + cfg.x_dim, (32, 32), temperature), obs, m


def test_per_point_reads_each_points_four_blocks_and_its_lookahead_flag() -> None:
    critic, obs, m = _critic("SR3")
    features = critic.features
    f = features(obs)
    start = features.out_dim - feature_size(m, True)
    points = features.per_point(f)
    assert points.shape == (len(obs), m, 5) and features.point_size == 5
    for k in range(m):
        for block in range(4):
            assert torch.equal(points[:, k, block], f[:, start + block * m + k])
        assert torch.equal(points[:, k, 4], f[:, start + 4 * m + 5 + k])
    assert points[:, :, 4].sum(dim=1).le(1).all()  # the lookahead one-hot


def test_at_a_rows_code_the_critic_reads_that_rows_features_and_z_moves_them() -> None:
    critic, obs, m = _critic("SA2", temperature=1e-4)
    f = critic.features(obs)
    points = critic.features.per_point(f)
    for row in (0, 3, m, 2 * m - 1):
        z = critic.codes[row].expand(len(obs), -1)
        action = torch.cat([z, torch.zeros(len(obs), 14)], dim=1)
        gathered = critic.state_input(obs, action)[:, f.shape[1] :]
        want = torch.cat([points[:, row % m], torch.full((len(obs), 1), float(row >= m))], dim=1)
        torch.testing.assert_close(gathered, want)
    # halfway between two observing rows, with the default temperature, the gradient of g in z is not 0
    critic.temperature = 0.02
    z = ((critic.codes[m + 2] + critic.codes[m + 3]) / 2).expand(len(obs), -1).clone().requires_grad_(True)
    action = torch.cat([z, torch.zeros(len(obs), 14)], dim=1)
    critic.state_input(obs, action)[:, f.shape[1] :].sum().backward()
    assert z.grad is not None and z.grad.abs().sum() > 0


def test_row_features_config_checks() -> None:
    with pytest.raises(ConfigError, match=r"row_features \(True\) needs decision_features \(False\)"):
        HaDMCConfig(freeze_table=True, row_features=True)
    with pytest.raises(ConfigError, match=r"and freeze_table \(False\)"):
        HaDMCConfig(decision_features=True, row_features=True)
    for bad in (0, -0.1, "0.02", True):
        with pytest.raises(ConfigError, match=r"row_temperature \(.*\) must be > 0"):
            HaDMCConfig(row_temperature=bad)
    assert not HaDMCConfig().row_features  # off by default


def test_a_run_with_the_option_keeps_its_codes_and_its_policy_file_replays(tmp_path) -> None:
    cfg = budget_config("smoke", 400, **RECIPE, row_features=True)
    result = train_hadmc("SR1", cfg, 0, tmp_path / "run", progress=False)
    saved = load_checkpoint(tmp_path / "run" / "checkpoint.pt", (RUN_KIND,))["agent"]
    critic_codes = saved["td3"]["critic"]["codes"]
    # the critic's codes are the decoder's table after training: the frozen table did not move
    assert torch.equal(critic_codes, torch.tanh(saved["decoder"]["table.weight"]).float())
    policy = HaDMCPolicy(result.policy_path)
    assert policy.cfg.row_features
    for d in load_deployments("SR1", "test")[:2]:
        episode = run_episode(policy, d)
        assert episode.stages and replay_stages(d, episode.stages) == episode.metrics


def test_select_by_critic_leaves_training_alone_and_its_policy_file_acts_as_the_agent(tmp_path) -> None:
    runs = {}
    for select in (False, True):
        cfg = budget_config("smoke", 600, **RECIPE, row_features=True, select_by_critic=select)
        train_hadmc("SR1", cfg, 0, tmp_path / str(select), progress=False)
        runs[select] = read_metrics(str(tmp_path / str(select)))
    trained = {k: v for k, v in runs[False].items() if not k[1].startswith(("eval/", "charts/steps"))}
    assert trained and trained == {k: v for k, v in runs[True].items() if k in trained}
    agent, scenario, cfg = load_agent(tmp_path / "True")
    assert cfg.select_by_critic and scenario == "SR1"
    policy = HaDMCPolicy(tmp_path / "True" / "policy_last.pt")
    assert policy.critic is not None
    deps = load_deployments("SR1", "test")[:3]
    by_agent = evaluate_objective(agent.greedy, deps)["eval/objective"]
    episodes = [run_episode(policy, d) for d in deps]
    assert by_agent == pytest.approx(np.mean([e.metrics["objective"] for e in episodes]), abs=1e-12)
    for d, episode in zip(deps, episodes, strict=True):
        assert replay_stages(d, episode.stages) == episode.metrics
    # the critic's choice is not the actor's nearest row everywhere (else the test shows nothing)
    nearest = HaDMCPolicy(tmp_path / "False" / "policy_last.pt")
    assert any(run_episode(nearest, d).stages != e.stages for d, e in zip(deps, episodes, strict=True))


def test_a_policy_file_that_selects_by_critic_needs_the_critic(tmp_path) -> None:
    cfg = budget_config("smoke", 200, **RECIPE, row_features=True, select_by_critic=True)
    setup = build_for_scenario(cfg, "SR1", make_generators(0), torch.device("cpu"))
    agent = setup.agent
    args = (cfg, "SR1", setup.obs_dim, setup.ranges, agent.td3.actor, agent.decoder, setup.shield, {})
    with pytest.raises(ConfigError, match=r"select_by_critic \(True\) needs the critic"):
        save_policy(tmp_path / "p.pt", *args)
    save_policy(tmp_path / "p.pt", *args, agent.td3.critic)
    assert HaDMCPolicy(tmp_path / "p.pt").critic is not None


def test_the_policy_file_keeps_q1_only_and_an_older_file_with_q2_slims_to_the_same_acts(tmp_path) -> None:
    cfg = budget_config("smoke", 200, **RECIPE, row_features=True, select_by_critic=True)
    setup = build_for_scenario(cfg, "SR1", make_generators(0), torch.device("cpu"))
    agent = setup.agent
    critic = agent.td3.critic
    save_policy(
        tmp_path / "p.pt",
        cfg,
        "SR1",
        setup.obs_dim,
        setup.ranges,
        agent.td3.actor,
        agent.decoder,
        setup.shield,
        {},
        critic,
    )
    data = load_checkpoint(tmp_path / "p.pt", (POLICY_KIND,))
    assert data["critic"] and not any(k.startswith("q2.") for k in data["critic"])
    assert set(data["critic"]) == {k for k in critic.state_dict() if not k.startswith("q2.")}
    # a file written before (with Q2) acts the same, and slims to a smaller file that acts the same
    old = dict(data)
    old["critic"] = {k: v.clone() for k, v in critic.state_dict().items()}
    save_checkpoint(tmp_path / "old.pt", POLICY_KIND, old)
    slim_policy_file(tmp_path / "old.pt", tmp_path / "slim.pt")
    assert (tmp_path / "slim.pt").stat().st_size < (tmp_path / "old.pt").stat().st_size
    d = load_deployments("SR1", "test")[0]
    stages = [run_episode(HaDMCPolicy(tmp_path / f), d).stages for f in ("p.pt", "old.pt", "slim.pt")]
    assert stages[0] and stages[0] == stages[1] == stages[2]
    # a critic missing a Q1 weight is refused
    broken = dict(old, critic={k: v for k, v in old["critic"].items() if k != "q1.0.weight"})
    save_checkpoint(tmp_path / "broken.pt", POLICY_KIND, broken)
    with pytest.raises(CheckpointError, match=r"malformed.*q1\.0\.weight"):
        HaDMCPolicy(tmp_path / "broken.pt")
