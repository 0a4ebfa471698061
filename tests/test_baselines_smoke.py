"""Every learned competitor of the registry: a few hundred training steps, then a policy from the
returned checkpoint plays test deployments whose traces replay to the same metrics.

Parametrised over the registry's learned entries, so a new learned competitor is tested for free.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib

import pytest
import torch

from drone_charger_marl.episodes import replay_stages, run_episode
from drone_charger_marl.errors import CheckpointError, ConfigError
from drone_charger_marl.standard_set import load_deployments
from leaderboard.competitors import Budget, TrainOptions, competitor_names, get_competitor

LEARNED = [n for n in competitor_names() if get_competitor(n).is_learned]
SMOKE = Budget("smoke", 800, "a few hundred steps (HaDMC: 500 of R_pi, then 300): the test budget")
CPU = TrainOptions(device="cpu", progress=False)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.mark.parametrize("name", LEARNED)
def test_train_evaluate_replay(name: str, tmp_path) -> None:
    comp = get_competitor(name)
    checkpoint = comp.train("SA1", SMOKE, 0, tmp_path / "run", CPU)
    assert (tmp_path / "run" / "metrics.csv").is_file()
    policy_bytes = pathlib.Path(checkpoint).read_bytes()
    # resuming a finished run (what a rerun sweep does) returns its policy without training more
    again_path = comp.train("SA1", SMOKE, 0, tmp_path / "run", dataclasses.replace(CPU, resume=True))
    assert pathlib.Path(again_path) == pathlib.Path(checkpoint)
    assert pathlib.Path(checkpoint).read_bytes() == policy_bytes, f"{name} retrained a finished run"
    policy = comp.make_policy("SA1", str(checkpoint))
    for d in load_deployments("SA1", "test")[:2]:
        rec = run_episode(policy, d, seed=0)
        assert rec.stages, f"{name} played no stage on {d.id}"
        replayed = replay_stages(d, rec.stages)
        for key, value in rec.metrics.items():
            if isinstance(value, float):
                assert math.isclose(replayed[key], value, rel_tol=1e-9, abs_tol=1e-12), (name, d.id, key)
            else:
                assert replayed[key] == value, (name, d.id, key)
        again = run_episode(comp.make_policy("SA1", str(checkpoint)), d, seed=0)
        assert again.stages == rec.stages, f"{name}'s policy is not deterministic on {d.id}"


@pytest.mark.parametrize("name", [n for n in ("DQN", "HPPO", "HyAR") if n in LEARNED])
def test_existing_run_needs_resume(name: str, tmp_path) -> None:
    comp = get_competitor(name)
    comp.train("SA1", Budget("smoke", 150), 0, tmp_path, CPU)
    with pytest.raises(ConfigError, match="resume"):
        comp.train("SA1", Budget("smoke", 150), 0, tmp_path, CPU)


@pytest.mark.parametrize("name", [n for n in ("DQN", "TD3", "PPO-Mask", "HPPO", "HyAR") if n in LEARNED])
def test_wrong_checkpoint_is_refused(name: str, tmp_path) -> None:
    bogus = tmp_path / "policy.pt"
    bogus.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError):
        get_competitor(name).make_policy("SA1", str(bogus))


# HPPO's and PPO-Mask's exact resume (the PPO core): tests/test_ppo_core.py.


def test_hyar_resume_repeats_the_uninterrupted_run(tmp_path, stop_loop_at) -> None:
    from baselines.hyar.config import budget_config
    from baselines.hyar.train import train

    cfg = budget_config("smoke", 450)
    train("SA1", cfg, 5, tmp_path / "a", device="cpu")
    calls = stop_loop_at(250)
    with pytest.raises(KeyboardInterrupt):
        train("SA1", cfg, 5, tmp_path / "b", device="cpu")
    train("SA1", cfg, 5, tmp_path / "b", device="cpu", resume=True)
    a = torch.load(tmp_path / "a" / "policy_last.pt", weights_only=True)
    b = torch.load(tmp_path / "b" / "policy_last.pt", weights_only=True)
    assert 250 <= calls[-1] < 450
    for part in ("actor", "vae"):
        assert all(torch.equal(a[part][k], b[part][k]) for k in a[part]), part
