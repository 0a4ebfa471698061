"""`dcmarl reproduce`: claim verdicts on synthetic results, the figures' helpers, and the pipeline
(fast: the non-learned competitors on one scenario; slow: every competitor at the smoke budget)."""

from __future__ import annotations

import numpy as np
import pytest

from drone_charger_marl.constants import SCENARIOS
from drone_charger_marl.errors import ConfigError, UnknownNameError
from hadmc.latent_study import LatentStudy
from leaderboard import claims
from leaderboard.cli import main
from leaderboard.plots import binned_curve
from leaderboard.ranking import group_cells
from leaderboard.reproduce import REPORT, ReproduceConfig, _reward_curves, _seed_coverage, reproduce
from leaderboard.sweep import SUBMISSION_FILE, SweepCell

OPT = 2.0


def _episodes(
    name: str, objective, seeds=(0,), success=lambda s, k: True, waiting=5.0, total=100.0
) -> list[dict]:
    """Synthetic stored episodes: 20 deployments per scenario; ``objective(scenario, k)``."""
    out = []
    for seed in seeds:
        for s in SCENARIOS:
            for k in range(20):
                out.append(
                    {
                        "submission_id": 0,
                        "competitor": name,
                        "version": "1",
                        "kind": "learned",
                        "budget": "cpu",
                        "seed": seed,
                        "scenario": s,
                        "deployment_id": f"{s}/test/{k:03d}",
                        "objective": objective(s, k) + 1e-4 * seed,
                        "success": success(s, k),
                        "total_time": total,
                        "flight_time": 50.0,
                        "observing_time": 30.0,
                        "charging_time": 15.0,
                        "waiting_time": waiting,
                    }
                )
    return out


def _verdicts(*groups: list[dict]) -> dict[str, claims.Claim]:
    cells = group_cells([e for g in groups for e in g])
    return {c.text: c for c in claims.evaluate_claims(cells, lambda _: OPT, n_boot=300)}


def test_claims_follow_their_definitions() -> None:
    rng = np.random.default_rng(0)
    noise = rng.uniform(-0.01, 0.01, size=(len(SCENARIOS), 20))
    grd = _episodes("GRD", lambda s, k: 1.0 + noise[SCENARIOS.index(s), k], waiting=50.0, total=200.0)
    hadmc = _episodes("HaDMC", lambda s, k: 1.3 + noise[SCENARIOS.index(s), k], seeds=(0, 1, 2), waiting=1.0)
    ml = _episodes(
        "HaDMC-ML",
        lambda s, k: (1.5 if s in ("SA1", "SA3") else 1.1) + noise[SCENARIOS.index(s), k],
        seeds=(0, 1, 2),
    )
    dqn = _episodes("DQN", lambda s, k: 0.0, success=lambda s, k: False)
    hyar = _episodes("HyAR", lambda s, k: 1.0 if s in ("SA4", "SR4") else 0.0)
    v = _verdicts(grd, hadmc, ml, dqn, hyar)
    assert v["DQN almost fails in all scenarios"].verdict == claims.HOLDS
    assert v["HPPO does not converge in most scenarios"].verdict == claims.UNSURE  # not run
    assert "not run: HPPO" in v["HPPO does not converge in most scenarios"].measured
    assert (
        v["HyAR converges poorly in almost all scenarios and learns only with 40 PoIs (SA4, SR4)"].verdict
        == claims.HOLDS
    )
    assert v["HaDMC beats GRD on objective in most scenarios"].verdict == claims.HOLDS
    assert v["HaDMC-ML performs better than HaDMC only on SA1 and SA3"].verdict == claims.HOLDS
    assert v["GRD almost always takes the longest time"].verdict == claims.HOLDS
    assert v["GRD waits the most (drone and charger)"].verdict == claims.HOLDS
    assert v["HaDMC waits less than the other three in most scenarios"].verdict == claims.HOLDS

    # the opposite results flip the verdicts
    ml_everywhere = _episodes("HaDMC-ML", lambda s, k: 1.5 + noise[SCENARIOS.index(s), k], seeds=(0, 1, 2))
    hadmc_low = _episodes("HaDMC", lambda s, k: 0.9 + noise[SCENARIOS.index(s), k], seeds=(0, 1, 2))
    dqn_good = _episodes("DQN", lambda s, k: 1.0)
    v = _verdicts(grd, hadmc_low, ml_everywhere, dqn_good)
    assert v["DQN almost fails in all scenarios"].verdict == claims.FAILS
    assert v["HaDMC beats GRD on objective in most scenarios"].verdict == claims.FAILS
    assert v["HaDMC-ML performs better than HaDMC only on SA1 and SA3"].verdict == claims.FAILS


def test_an_ablation_claim_whose_sides_differ_beyond_the_ablation_is_confounded() -> None:
    noise = lambda s, k: 0.01 * (k % 3)  # noqa: E731
    full = _episodes("HaDMC", lambda s, k: 1.3 + noise(s, k), seeds=(0, 1))
    ml = _episodes("HaDMC-ML", lambda s, k: 1.0 + noise(s, k), seeds=(0, 1))
    aae = _episodes("HaDMC-AAE", lambda s, k: 1.0 + noise(s, k), seeds=(0, 1))
    cells = group_cells(full + ml + aae)
    aae_claim = "HaDMC-AAE does not perform as well as HaDMC in most scenarios"
    ml_claim = "HaDMC-ML performs better than HaDMC only on SA1 and SA3"
    same = {"lr": 3e-4, "policy_delay": 2}

    def verdicts(configs):  # noqa: ANN001, ANN202
        out = claims.evaluate_claims(cells, lambda _: OPT, n_boot=300, configs=configs)
        return {c.text: c for c in out}

    configs = {
        n: [{**same, "variant": v}]
        for n, v in (("HaDMC", "full"), ("HaDMC-ML", "no_ml"), ("HaDMC-AAE", "no_aae"))
    }
    v = verdicts(configs)
    assert v[aae_claim].verdict == claims.HOLDS  # only the variant differs
    assert v[ml_claim].verdict == claims.FAILS
    # the old cpu recipe: HaDMC trained with options its ablations were not
    v = verdicts({**configs, "HaDMC": [{"lr": 3e-4, "policy_delay": 2, "variant": "full", "shield": True}]})
    for text in (aae_claim, ml_claim):
        assert v[text].verdict == claims.CONFOUNDED and "shield" in v[text].measured
    v = verdicts({**configs, "HaDMC-AAE": []})
    assert v[aae_claim].verdict == claims.CONFOUNDED and "unknown" in v[aae_claim].measured
    # other versions of the two sides are never compared as an ablation
    cells = group_cells(full + [{**e, "version": "2"} for e in aae])
    claim = {c.text: c for c in claims.evaluate_claims(cells, lambda _: OPT, n_boot=300)}[aae_claim]
    assert claim.verdict == claims.CONFOUNDED and "version 1 vs 2" in claim.measured
    # nor sides trained on other distributions (or with other env options)
    cells = group_cells(full + [{**e, "training": "generator"} for e in aae])
    claim = {c.text: c for c in claims.evaluate_claims(cells, lambda _: OPT, n_boot=300)}[aae_claim]
    assert claim.verdict == claims.CONFOUNDED and "training - vs generator" in claim.measured


def test_claims_with_equal_results_are_ties_not_wins() -> None:
    same = lambda s, k: 1.0 + 0.01 * (k % 3)  # noqa: E731
    v = _verdicts(_episodes("GRD", same), _episodes("HaDMC", same, seeds=(0, 1)))
    claim = v["HaDMC beats GRD on objective in most scenarios"]
    assert claim.verdict == claims.UNSURE and "beats GRD on 0/8, loses on 0" in claim.measured


def test_time_claims_need_enough_common_completed_deployments() -> None:
    grd = _episodes("GRD", lambda s, k: 1.0, waiting=50.0, total=200.0)
    rare = _episodes("HaDMC", lambda s, k: 0.1, success=lambda s, k: k < 5, total=300.0)  # 5 of 20 done
    claim = _verdicts(grd, rare)["GRD almost always takes the longest time"]
    assert claim.verdict == claims.UNSURE and "largest on 0/0" in claim.measured
    often = _episodes("HaDMC", lambda s, k: 0.1, success=lambda s, k: k < 15, total=300.0)
    claim = _verdicts(grd, often)["GRD almost always takes the longest time"]
    assert claim.verdict == claims.FAILS and "SA1 HaDMC (15 deployments" in claim.measured


def test_binned_curve_means_per_bin_and_band_over_runs() -> None:
    a = (np.array([0, 10, 60, 90]), np.array([1.0, 3.0, 5.0, 7.0]))
    b = (np.array([20, 70]), np.array([4.0, 9.0]))
    x, mean, lo, hi = binned_curve([a, b], total_steps=100, bins=2)
    assert x.tolist() == [25.0, 75.0]
    assert mean.tolist() == [3.0, 7.5] and lo.tolist() == [2.0, 6.0] and hi.tolist() == [4.0, 9.0]
    _, mean, _, _ = binned_curve([a], total_steps=100, bins=4)
    assert np.isnan(mean[1]) and mean[0] == 2.0


def test_latent_study_csv_round_trip(tmp_path) -> None:
    study = LatentStudy("SA4", (1, 6), (2, 14, 19), np.arange(6.0).reshape(2, 3) / 7, np.ones((2, 3)) / 3)
    study.to_csv(tmp_path / "s.csv")
    back = LatentStudy.from_csv("SA4", tmp_path / "s.csv")
    assert (back.kappa1, back.kappa2) == (study.kappa1, study.kappa2)
    assert np.array_equal(back.table_variance, study.table_variance)
    (tmp_path / "bad.csv").write_text("kappa1,kappa2\n1\n")
    with pytest.raises(ConfigError, match="bad.csv"):
        LatentStudy.from_csv("SA4", tmp_path / "bad.csv")


def test_seed_coverage_lists_learned_cells_with_fewer_than_three_seeds() -> None:
    full = _episodes("HaDMC", lambda s, k: 1.0, seeds=(0, 1, 2))
    part = [
        e
        for e in _episodes("DQN", lambda s, k: 1.0, seeds=(0, 1, 2))
        if e["seed"] == 0 or e["scenario"] == "SA1"
    ]
    grd = _episodes("GRD", lambda s, k: 1.0)  # registered as a heuristic: one seed is all it needs
    coverage = _seed_coverage(group_cells(full + part + grd), ["HaDMC", "DQN", "GRD"])
    assert coverage == [("DQN", "SA1: 0,1,2, SA2: 0, SA3: 0, SA4: 0, SR1: 0, SR2: 0, SR3: 0, SR4: 0")]


def test_reward_curves_come_from_finished_cells_only(tmp_path) -> None:
    cfg = ReproduceConfig(budget="smoke", seeds=(0, 1), runs_dir=tmp_path)
    for seed in (0, 1):
        cdir = SweepCell("DQN", "SA1", seed, "smoke").directory(tmp_path)
        cdir.mkdir(parents=True)
        (cdir / "metrics.csv").write_text(f"step,key,value\n10,charts/episodic_return,{seed}.5\n")
    (SweepCell("DQN", "SA1", 0, "smoke").directory(tmp_path) / SUBMISSION_FILE).write_text("{}")
    curves = _reward_curves(cfg, ["DQN", "GRD"], ["SA1"])  # seed 1 is still training: left out
    assert list(curves) == ["DQN"] and len(curves["DQN"]["SA1"]) == 1
    steps, values = curves["DQN"]["SA1"][0]
    assert steps.tolist() == [10] and values.tolist() == [0.5]


def test_reproduce_rejects_bad_arguments(tmp_path) -> None:
    with pytest.raises(ConfigError, match="seeds"):
        ReproduceConfig(seeds=())
    with pytest.raises(ConfigError, match="SA9"):
        ReproduceConfig(scenarios=("SA9",))
    with pytest.raises(UnknownNameError, match="huge"):
        ReproduceConfig(budget="huge")
    with pytest.raises(UnknownNameError, match="NoSuchAlgo"):
        ReproduceConfig(competitors=("NoSuchAlgo",)).names()


def test_reproduce_non_learned_competitors_and_rerun_reuses_cells(tmp_path, capsys) -> None:
    args = [
        "reproduce",
        "--budget",
        "smoke",
        "--seeds",
        "0",
        "--scenarios",
        "SA1",
        "--competitors",
        "GRD,GRD-ED,OPT",
        "--out",
        str(tmp_path / "report"),
        "--runs-dir",
        str(tmp_path / "runs"),
        "--latent-scenarios",
        "none",
        "--workers",
        "1",
        "--no-progress",
        "--bootstrap",
        "200",
    ]
    assert main(args) == 0
    report = (tmp_path / "report" / REPORT).read_text()
    assert "| GRD | 0.712 [" in report  # GRD's fraction of the optimum on SA1 (docs/optimal.md)
    assert "| OPT | 1.000 [1.000, 1.000] |" in report
    assert "GRD always spends the longest time observing" in report
    for fig in (
        "objective.png",
        "time_assignment.png",
        "map_SA1_test_000_GRD.png",
        "map_SA1_test_000_OPT.png",
    ):
        assert f"]({fig})" in report and (tmp_path / "report" / fig).stat().st_size > 1000
    assert "reward_curves" not in report  # no learned competitor, no curves
    assert "3 newly stored" in report
    assert main(args) == 0  # everything is reused
    assert "0 newly stored, 3 reused" in (tmp_path / "report" / REPORT).read_text()
    assert main([*args[:-2], "--bootstrap", "0"]) == 2
    assert "n_boot" in capsys.readouterr().err
    learned = [*args[:8], "GRD,DQN", *args[9:], "--no-train"]  # DQN never trained: missing, not run
    assert main(learned) == 0
    report = (tmp_path / "report" / REPORT).read_text()
    assert "1 missing (not trained)" in report and "**Missing cells: 1**" in report
    assert "| GRD | 0.712 [" in report and "| DQN |" not in report
    assert not (tmp_path / "runs" / "DQN").exists()


@pytest.mark.slow
def test_reproduce_smoke_budget_end_to_end(tmp_path) -> None:
    """The whole pipeline at the smoke budget: every competitor, scenario, figure and claim."""
    cfg = ReproduceConfig(
        budget="smoke",
        seeds=(0,),
        out_dir=tmp_path / "report",
        runs_dir=tmp_path / "runs",
        latent_scenarios=("SA4",),
        latent_kappa1=(1, 10),
        latent_kappa2=(1, 6),
        latent_pretrain_steps=20,
        n_boot=200,
    )
    result = reproduce(cfg, command="dcmarl reproduce --budget smoke (test)", progress=False)
    assert [o for o in result.outcomes if o.status == "failed"] == []
    assert len(result.outcomes) == len(cfg.names()) * len(SCENARIOS)
    assert len(result.claims) == 16 and all(
        c.verdict in (claims.HOLDS, claims.FAILS, claims.UNSURE) for c in result.claims
    )
    names = {p.name for p in result.figures}
    assert {"reward_curves_SA.png", "reward_curves_SR.png", "objective.png", "latent_SA4.png"} <= names
    assert all(p.is_file() for p in result.figures)
    assert "not run:" not in result.report.read_text()  # every competitor ran


def test_the_cells_archive_is_rebuilt_from_the_cells_byte_for_byte(tmp_path) -> None:
    import tarfile

    from leaderboard.reproduce import write_cells_archive

    runs = tmp_path / "runs"
    for name, seed in (("GRD", 0), ("HaDMC", 1)):
        cell = runs / name / "cpu" / "SA1" / f"seed{seed}"
        cell.mkdir(parents=True)
        (cell / "submission.json").write_text(f'{{"competitor": "{name}"}}')
        (cell / "metrics.csv").write_text("step,key,value\n")
        (cell / "checkpoint.pt").write_bytes(b"not kept")
    (runs / "TD3" / "cpu" / "SA1" / "seed0").mkdir(parents=True)  # unfinished: no submission
    assert write_cells_archive(runs, tmp_path / "a.tar.xz") == 2
    first = (tmp_path / "a.tar.xz").read_bytes()
    assert write_cells_archive(runs, tmp_path / "a.tar.xz") == 2
    assert (tmp_path / "a.tar.xz").read_bytes() == first  # no change in git unless the cells change
    with tarfile.open(tmp_path / "a.tar.xz") as tar:
        names = tar.getnames()
    assert names == [
        "./GRD/cpu/SA1/seed0/submission.json",
        "./GRD/cpu/SA1/seed0/metrics.csv",
        "./HaDMC/cpu/SA1/seed1/submission.json",
        "./HaDMC/cpu/SA1/seed1/metrics.csv",
    ]


def test_a_config_field_added_after_a_cell_was_trained_counts_at_its_default(tmp_path) -> None:
    """HaDMC seed 0 trained before num_envs / train_freq / gradient_steps existed (its config.json
    lacks them), seed 1 after (1, 1, 1), HaDMC-AAE only seed 0: the same config, so no confound; a
    real difference still is one."""
    import json

    from hadmc.config import budget_config
    from leaderboard.reproduce import _training_configs

    cfg = ReproduceConfig(budget="cpu", seeds=(0, 1), runs_dir=tmp_path, scenarios=("SA1",))
    for name, variant in (("HaDMC", "full"), ("HaDMC-AAE", "no_aae")):
        full = budget_config("cpu", 40_000, variant).to_dict()
        old = {k: v for k, v in full.items() if k not in ("num_envs", "train_freq", "gradient_steps")}
        for seed, config in ((0, old), (1, full))[: 2 if name == "HaDMC" else 1]:
            cdir = SweepCell(name, "SA1", seed, "cpu").directory(tmp_path)
            cdir.mkdir(parents=True)
            (cdir / "config.json").write_text(json.dumps({"scenario": "SA1", "seed": seed, "config": config}))
    configs = _training_configs(cfg, ["HaDMC", "HaDMC-AAE"])
    cells = group_cells(_episodes("HaDMC", lambda s, k: 1.0) + _episodes("HaDMC-AAE", lambda s, k: 1.0))
    evidence = claims.Evidence(cells, lambda _: 1.0, n_boot=10, seed=0, configs=configs)
    assert evidence.confounds("HaDMC-AAE", "HaDMC", "variant") == []
    configs["HaDMC"][0]["lr"] = 1e-3
    evidence = claims.Evidence(cells, lambda _: 1.0, n_boot=10, seed=0, configs=configs)
    assert [c for c in evidence.confounds("HaDMC-AAE", "HaDMC", "variant") if c.startswith("lr")]


def test_a_reproduction_reports_the_training_of_its_own_cells(tmp_path) -> None:
    """A store shared with other submissions may hold the same competitor trained with other env
    options: the report keeps, per learned cell, the episodes of the training its cell file declares."""
    import json

    from leaderboard.reproduce import _cell_trainings, _this_run

    cfg = ReproduceConfig(budget="cpu", seeds=(0,), runs_dir=tmp_path, scenarios=("SA1",))
    cdir = SweepCell("HPPO", "SA1", 0, "cpu").directory(tmp_path)
    cdir.mkdir(parents=True)
    (cdir / SUBMISSION_FILE).write_text(
        json.dumps({"env": {"reward": "sparse"}, "train_distribution": "split"})
    )
    trainings = _cell_trainings(cfg, ["HPPO", "GRD"])
    assert trainings == {("HPPO", "SA1", 0): "split, reward=sparse"}
    own = [{**e, "training": "split, reward=sparse"} for e in _episodes("HPPO", lambda s, k: 1.0)]
    other = [
        {**e, "training": "generator, reward=sparse", "submission_id": 1}
        for e in _episodes("HPPO", lambda s, k: 2.0)
    ]
    grd = [{**e, "kind": "heuristic", "budget": None} for e in _episodes("GRD", lambda s, k: 1.0)]
    kept = _this_run(own + other + grd, cfg, ["HPPO", "GRD"], trainings)
    assert {(e["competitor"], e.get("training")) for e in kept} == {
        ("HPPO", "split, reward=sparse"),
        ("GRD", None),
    }
    assert all(e["scenario"] == "SA1" for e in kept)
