"""A registered learned name stands for its registered config: a checkpoint trained with a changed
learner setting (``dcmarl train --set lr=...``) or at another budget is refused by ``evaluate``
under that budget and by the re-run of a submission, naming the fields; env options, which the
submission records apart, and run settings are not changes (``Competitor.config_changes``)."""

from __future__ import annotations

import copy
import dataclasses
import pathlib

import pytest

from baselines.common.budget import config_changes
from baselines.common.checkpoint import load_checkpoint, save_checkpoint
from baselines.ppo.config import budget_config
from drone_charger_marl.constants import SCENARIOS
from drone_charger_marl.errors import ConfigError, SubmissionError
from leaderboard.competitors import registry
from leaderboard.evaluation import checkpoint_index, evaluate, verify_by_rerun
from leaderboard.verify import file_sha256

SCENARIO = "SA1"


def _tweaked(reference: str, path: pathlib.Path, **fields) -> pathlib.Path:
    """A copy of ``reference`` whose saved config says ``fields`` (the weights are the same)."""
    data = copy.deepcopy(load_checkpoint(reference, ("ppo-policy",)))
    data["config"].update(fields)
    save_checkpoint(path, data["kind"], data)
    return path


def test_every_shipped_learned_checkpoint_is_its_registered_config_at_cpu():
    """No false alarm: every registered learned competitor gives ``config_changes``, and each
    reference checkpoint it ships (trained at ``cpu``) has none there."""
    checked = 0
    for c in registry().values():
        if not c.is_learned:
            continue
        assert c.config_changes is not None, c.name
        for s in SCENARIOS:
            ref = c.reference_checkpoint(s)
            if ref is not None:
                assert c.config_changes(ref, "cpu") == {}, (c.name, s)
                checked += 1
    assert checked >= 8


def test_a_checkpoint_evaluated_at_another_budget_is_refused_naming_the_fields():
    ref = registry()["HaDMC"].reference_checkpoint(SCENARIO)
    with pytest.raises(
        ConfigError,
        match=r"not trained with HaDMC 2\.0's config at budget 'paper': total_steps=40000 \(registered: 8000000\), lr=0\.0003 \(registered: 4e-05\).* and 3 more",
    ):
        evaluate("HaDMC", [SCENARIO], budget="paper", checkpoint=ref, progress=False)


def test_a_changed_learner_setting_is_refused_an_env_option_is_not(tmp_path):
    ref = registry()["HPPO"].reference_checkpoint(SCENARIO)
    lr = _tweaked(ref, tmp_path / "lr.pt", lr=1e-3)
    with pytest.raises(ConfigError, match=r"lr=0\.001 \(registered: 0\.0003\)") as e:
        evaluate("HPPO", [SCENARIO], budget="cpu", checkpoint=str(lr), progress=False)
    assert "register the changed learner under its own name" in str(e.value)
    # the same setting changed in the checkpoint's config is seen by config_changes directly
    assert registry()["HPPO"].config_changes(str(lr), "cpu") == {"lr": (1e-3, 3e-4)}
    # an env option the submission records (and the board shows) is not a change of the method
    relative = _tweaked(ref, tmp_path / "rel.pt", observation="relative", train_distribution="generator")
    assert registry()["HPPO"].config_changes(str(relative), "cpu") == {}
    # without a budget nothing is compared: the row's budget is '-', never a named budget's
    sub = evaluate("HPPO", [SCENARIO], budget=None, checkpoint=str(lr), progress=False)
    assert sub["budget"] is None


def test_a_submission_re_run_from_a_changed_config_is_refused(tmp_path):
    """The traces of the tweaked file equal the reference's (same weights), so only the config
    check can tell: refused, naming the field."""
    ref = registry()["HPPO"].reference_checkpoint(SCENARIO)
    honest = evaluate("HPPO", [SCENARIO], budget="cpu", progress=False)
    ckdir = tmp_path / "ck"
    ckdir.mkdir()
    lr = _tweaked(ref, ckdir / "lr.pt", lr=1e-3)
    claims = copy.deepcopy(honest)
    claims["checkpoints"] = {SCENARIO: file_sha256(lr)}
    with pytest.raises(SubmissionError, match=r"lr=0\.001 \(registered: 0\.0003\)"):
        verify_by_rerun(claims, registered=registry(), checkpoint_files=checkpoint_index(ckdir))
    (ckdir / "ref.pt").write_bytes(pathlib.Path(ref).read_bytes())
    verify_by_rerun(honest, registered=registry(), checkpoint_files=checkpoint_index(ckdir))


def test_config_changes_compares_saved_configs_as_json_and_skips_run_settings():
    registered = budget_config("cpu", 40_000, "HPPO")
    saved = registered.to_dict()
    saved["hidden"] = list(saved["hidden"])  # a tuple saved and read back
    saved["checkpoint_every"] = 1  # a run setting
    del saved["generator_deployments"]  # written before the field existed: counts at its default
    assert config_changes(saved, registered) == {}
    saved["hidden"] = [64, 64]
    saved["reward"] = "rate"
    assert config_changes(saved, registered) == {
        "hidden": ([64, 64], [128, 128]),
        "reward": ("rate", "sparse"),
    }
    # the PPO learners build the registered config with the checkpoint's recorded env options, so
    # an option's own defaults (the rate reward's scale of 1) are not a change
    rate = registered.to_dict() | {"reward": "rate", "reward_scale": 1.0}
    assert config_changes(rate, budget_config("cpu", 40_000, "HPPO", reward="rate")) == {}
    changed_default = dataclasses.replace(registered, generator_deployments=7)
    assert "generator_deployments" in config_changes(saved, changed_default)


def test_checkpoints_of_one_submission_trained_differently_are_refused(tmp_path):
    """One submission has one ``env`` and one ``train_distribution``: a re-run whose checkpoints
    record two trainings is refused as a submission error, not a crash."""
    hppo = registry()["HPPO"]
    honest = evaluate("HPPO", ["SA1", "SA2"], budget="cpu", progress=False)
    ckdir = tmp_path / "ck"
    ckdir.mkdir()
    (ckdir / "sa1.pt").write_bytes(pathlib.Path(hppo.reference_checkpoint("SA1")).read_bytes())
    other = _tweaked(hppo.reference_checkpoint("SA2"), ckdir / "sa2.pt", train_distribution="generator")
    mixed = copy.deepcopy(honest)
    mixed["checkpoints"]["SA2"] = file_sha256(other)
    with pytest.raises(SubmissionError, match="were trained differently"):
        verify_by_rerun(mixed, registered=registry(), checkpoint_files=checkpoint_index(ckdir))
