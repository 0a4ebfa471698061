"""OPT: certified optimum, replay in the reference simulator, stored optima, MILP cross-check."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

from baselines.grd import GRDPolicy
from baselines.optimal import OPTPolicy, SolverError, solve
from baselines.optimal.dp import GAP_TOLERANCE
from baselines.optimal.milp import solve_milp
from drone_charger_marl import constants as C
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.episodes import replay_stages, run_episode
from drone_charger_marl.errors import UnknownNameError
from drone_charger_marl.generation import generate_deployment
from drone_charger_marl.optima import load_optima, optimal_objective
from drone_charger_marl.simulator import Simulator
from drone_charger_marl.standard_set import get_deployment, load_deployments

sys.path.insert(0, os.path.dirname(__file__))
import independent_spec as ind  # noqa: E402

TEST_SET = [d for s in C.SCENARIOS for d in load_deployments(s, "test")]


@pytest.fixture(scope="module")
def test_solutions() -> dict[str, object]:
    return {d.id: solve(d) for d in TEST_SET}


def test_every_test_deployment_replays_to_its_claimed_objective(test_solutions: dict) -> None:
    assert len(test_solutions) == 400
    for d in TEST_SET:
        sol = test_solutions[d.id]
        metrics = replay_stages(d, sol.schedule)
        assert metrics["success"], d.id
        assert metrics["objective"] == sol.objective, d.id
        assert sol.gap <= GAP_TOLERANCE and sol.iterations <= 10, d.id
        assert len(sol.schedule) <= C.TRUNCATION_FACTOR * (d.n + 1)


def test_independent_simulator_agrees_on_every_test_schedule(test_solutions: dict) -> None:
    """tests/independent_spec.py, written from SPEC alone, replays OPT's schedules too."""
    for d in TEST_SET:
        sol = test_solutions[d.id]
        env = ind.SpecEnv(ind.World.from_deployment(d))
        for st in sol.schedule:
            (a, tau), (ck, tau_c) = st["drone_0"], st["charger_0"]
            env.step(int(a), tau, int(ck), tau_c)
        metrics = env.metrics()
        assert metrics["success"], d.id
        assert metrics["objective"] == pytest.approx(sol.objective, rel=1e-9, abs=0), d.id


def test_stored_optima_are_the_solved_ones(test_solutions: dict) -> None:
    for d in TEST_SET:
        assert optimal_objective(d.id) == pytest.approx(test_solutions[d.id].objective, rel=1e-12, abs=0)


def test_stored_optima_cover_every_standard_deployment_and_a_train_sample_resolves() -> None:
    optima = load_optima()
    ids = {d.id for s in C.SCENARIOS for split in C.SPLITS for d in load_deployments(s, split)}
    assert set(optima) == ids and len(ids) == 1200
    rng = np.random.default_rng(3)
    train = sorted(i for i in ids if "/train/" in i)
    for ident in rng.choice(train, size=24, replace=False):
        assert solve(get_deployment(str(ident))).objective == pytest.approx(optima[ident], rel=1e-12, abs=0)


def test_unknown_id_names_it() -> None:
    with pytest.raises(UnknownNameError, match="SA9/test/000"):
        optimal_objective("SA9/test/000")


@pytest.mark.parametrize("scenario", C.SCENARIOS)
def test_live_policy_gets_the_claimed_objective(scenario: str, test_solutions: dict) -> None:
    policy = OPTPolicy()
    for d in load_deployments(scenario, "test")[:5]:
        rec = run_episode(policy, d)
        assert rec.metrics["success"]
        assert rec.metrics["objective"] == test_solutions[d.id].objective


def test_opt_dominates_grd(test_solutions: dict) -> None:
    for d in TEST_SET[::4]:
        grd = run_episode(GRDPolicy(), d).metrics["objective"]
        assert grd <= test_solutions[d.id].objective * (1 + 1e-12), d.id


def perturbed_objective(d: Deployment, stages: list[dict[str, list[float]]]) -> float:
    """Objective of a stage list played until the episode ends (a failure scores 0)."""
    sim = Simulator(d)
    for st in stages:
        if sim.finished:
            break
        sim.step(int(st["drone_0"][0]), st["drone_0"][1], int(st["charger_0"][0]), st["charger_0"][1])
    return sim.objective


def test_no_perturbed_schedule_beats_the_optimum() -> None:
    """Random changes of observation and charging times, replayed: never better than OPT."""
    rng = np.random.default_rng(0)
    for d in load_deployments("SA2", "test")[:5] + load_deployments("SR1", "test")[:5]:
        sol = solve(d)
        for _ in range(20):
            stages = [{k: list(v) for k, v in st.items()} for st in sol.schedule]
            for st in stages:
                if st["drone_0"][0] == 1:
                    st["drone_0"][1] += float(rng.normal(0, 0.5))
                else:
                    st["charger_0"][1] += float(rng.normal(0, 0.3))
            assert perturbed_objective(d, stages) <= sol.objective * (1 + 1e-12)


def test_solve_is_deterministic() -> None:
    d = get_deployment("SR3/test/004")
    a, b = solve(d), solve(d)
    assert a.schedule == b.schedule and a.objective == b.objective


def test_large_generated_deployment_solves_and_replays() -> None:
    d = generate_deployment("A", 80, 32, seed=5)
    sol = solve(d)
    assert replay_stages(d, sol.schedule)["objective"] == sol.objective > 0
    assert sol.gap <= GAP_TOLERANCE


def test_bad_input_and_unsupported_instances_raise() -> None:
    with pytest.raises(TypeError, match="Deployment"):
        solve("SA1/test/000")  # type: ignore[arg-type]
    tiny = Deployment(
        id="tiny",
        scenario="custom",
        type="R",
        seed=None,
        poi_xy=np.array([[520.0, 560.0], [560.0, 480.0]]),
        tau_min=np.array([4.0, 4.0]),
        tau_max=np.array([6.0, 6.0]),
        cp_xy=np.array([[500.0, 500.0], [600.0, 600.0]]),
    )
    with pytest.raises(SolverError, match="tiny"):
        solve(tiny)


# A sample of n = 10 deployments; SA1/train/055's optimum starts with a stop before p_1.
MILP_SAMPLE = [
    "SA1/test/000",
    "SA1/test/002",
    "SA1/train/055",
    "SR1/test/001",
    "SR1/test/002",
    "SR1/test/000",
]


@pytest.mark.parametrize("ident", MILP_SAMPLE)
def test_milp_one_stop_per_gap_matches_dp(ident: str) -> None:
    d = get_deployment(ident)
    assert solve_milp(d, max_stops=1).objective == pytest.approx(solve(d).objective, rel=1e-6)


def test_milp_back_to_back_stops_matches_dp() -> None:
    d = get_deployment("SA1/test/002")
    assert solve_milp(d, max_stops=2).objective == pytest.approx(solve(d).objective, rel=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("ident", [f"{s}/test/{k:03d}" for s in ("SA1", "SR1") for k in range(10)])
def test_milp_two_stops_per_gap_matches_dp_slow(ident: str) -> None:
    d = get_deployment(ident)
    assert solve_milp(d, max_stops=2).objective == pytest.approx(solve(d).objective, rel=1e-6)


def test_cli_solve_prints_the_schedule_and_renders(tmp_path, capsys) -> None:  # noqa: ANN001
    from leaderboard import cli

    out = tmp_path / "opt.png"
    assert cli.main(["solve", "--deployment", "SR2/test/019", "--render", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"{optimal_objective('SR2/test/019'):.9f}" in text and "fly home" in text
    assert out.stat().st_size > 1000
    assert cli.main(["solve", "--deployment", "SR2/test/999"]) == 2
    assert "SR2/test/999" in capsys.readouterr().err


def test_evaluate_opt_and_grd_ed_submissions() -> None:
    from leaderboard.competitors import get_competitor
    from leaderboard.evaluation import evaluate

    assert get_competitor("OPT").is_oracle and get_competitor("GRD-ED").kind == "heuristic"
    sub = evaluate("OPT", ["SR1"], "test", progress=False)
    episodes = sub["results"][0]["episodes"]
    assert len(episodes) == 50
    for ep in episodes:
        assert ep["metrics"]["objective"] == pytest.approx(optimal_objective(ep["deployment_id"]), rel=1e-12)
        assert (
            replay_stages(get_deployment(ep["deployment_id"]), ep["stages"])["objective"]
            == ep["metrics"]["objective"]
        )
