"""GRD-ED: GRD's route with early dispatch; never worse than GRD, never better than OPT."""

from __future__ import annotations

import pytest

from baselines.grd import GRDPolicy, grd_decision, grd_stage
from baselines.grd_ed import GRDEDPolicy, early_dispatch, early_dispatch_decision, grd_route
from drone_charger_marl import constants as C
from drone_charger_marl.episodes import replay_stages, run_episode
from drone_charger_marl.optima import optimal_objective
from drone_charger_marl.simulator import Simulator
from drone_charger_marl.standard_set import load_deployments


def test_early_dispatch_sends_the_charger_to_the_next_rendezvous() -> None:
    route = [
        (1, 7.0, 0, 0.0),
        (1, 6.0, 0, 0.0),
        (0, 0.0, 2, 9.0),
        (1, 8.0, 2, 0.0),
        (0, 0.0, 1, 5.0),
        (1, 6.0, 1, 0.0),
        (1, 0.0, 1, 0.0),
    ]
    assert early_dispatch(route) == [
        (1, 7.0, 2, 0.0),
        (1, 6.0, 2, 0.0),
        (0, 0.0, 2, 9.0),
        (1, 8.0, 1, 0.0),
        (0, 0.0, 1, 5.0),
        (1, 6.0, 1, 0.0),
        (1, 0.0, 1, 0.0),
    ]


@pytest.mark.parametrize("scenario", C.SCENARIOS)
def test_same_route_as_grd_never_slower_never_above_opt(scenario: str) -> None:
    for d in load_deployments(scenario, "test"):
        grd = run_episode(GRDPolicy(), d)
        ed = run_episode(GRDEDPolicy(), d)
        g, e = grd.metrics, ed.metrics
        assert e["success"] == g["success"], d.id
        if not g["success"]:
            assert e["objective"] == 0.0
            continue
        assert e["charging_stops"] == g["charging_stops"] and e["utility"] == pytest.approx(
            g["utility"], abs=1e-12
        )
        assert [s["drone_0"] for s in ed.stages] == [s["drone_0"] for s in grd.stages]
        assert e["waiting_time"] <= g["waiting_time"] + 1e-9
        assert g["objective"] <= e["objective"] * (1 + 1e-12)
        assert e["objective"] <= optimal_objective(d.id) * (1 + 1e-12)
        assert replay_stages(d, ed.stages)["objective"] == e["objective"]


def test_planned_route_is_grds() -> None:
    d = load_deployments("SR2", "test")[3]
    route, gave_up = grd_route(Simulator(d))
    stages = run_episode(GRDPolicy(), d).stages
    assert not gave_up and [[a, tau] for a, tau, _, _ in route] == [s["drone_0"] for s in stages]


def test_strictly_better_than_grd_on_average() -> None:
    ds = load_deployments("SA2", "test")
    grd = sum(run_episode(GRDPolicy(), d).metrics["objective"] for d in ds)
    ed = sum(run_episode(GRDEDPolicy(), d).metrics["objective"] for d in ds)
    assert ed > 1.1 * grd


def test_grd_failure_is_kept_and_run_is_deterministic() -> None:
    failing = [
        d for d in load_deployments("SR1", "test") if not run_episode(GRDPolicy(), d).metrics["success"]
    ]
    assert failing, "SR1/test has deployments where GRD fails"
    for d in failing:
        rec = run_episode(GRDEDPolicy(), d)
        assert not rec.metrics["success"] and rec.metrics["objective"] == 0.0
    d = load_deployments("SA3", "test")[7]
    assert run_episode(GRDEDPolicy(), d).stages == run_episode(GRDEDPolicy(), d).stages


@pytest.mark.parametrize("scenario", ["SA1", "SR1", "SR4"])
def test_state_based_decision_plays_the_planned_stages(scenario: str) -> None:
    for d in load_deployments(scenario, "test")[:10]:
        planned = run_episode(GRDEDPolicy(), d)
        sim, stages = Simulator(d), []
        while not sim.finished:
            decision = early_dispatch_decision(sim)
            if decision is None:
                break
            a, tau, ck, tau_c = grd_stage(sim, decision)
            stages.append({"drone_0": [a, tau], "charger_0": [ck, tau_c]})
            sim.step(a, tau, ck, tau_c)
        assert stages == planned.stages, d.id
        assert sim.objective == planned.metrics["objective"]


def test_state_based_decision_acts_off_grds_route() -> None:
    """From a state GRD never reaches (a half charge), the move is still GRD's rule with early dispatch."""
    d = load_deployments("SA2", "test")[0]
    sim = Simulator(d)
    sim.step(0, 0.0, 1, 0.0)  # fly to charging point 1 and take no charge
    decision = early_dispatch_decision(sim)
    assert decision is not None
    a, ck, _ = decision
    ahead = Simulator(d)
    ahead.step(0, 0.0, 1, 0.0)
    assert a == grd_decision(ahead)[0]
    if a == 1:  # the charger heads for GRD's next rendezvous from this state
        while (step := grd_decision(ahead))[0] == 1:
            ahead.step(*grd_stage(ahead, step))
        assert ck == step[1]
