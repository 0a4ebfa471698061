"""experiments/route_vs_grd.py: GRD's own schedule is never early and observes fully; a charge made
while GRD's test passes counts as early."""

from __future__ import annotations

from baselines.grd import GRDPolicy
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.standard_set import load_deployments
from experiments.route_vs_grd import diagnose


def test_grd_is_never_early_and_an_early_charge_is_counted() -> None:
    deployments = load_deployments("SA2", "test")[:3]
    episodes = [run_episode(GRDPolicy(), d).to_dict() for d in deployments]
    assert diagnose(episodes) == {"early_charges": 0.0, "tau_over_tau_max": 1.0}
    first = episodes[0]
    charge = {"drone_0": [0, 0.0], "charger_0": [0, 0.0]}  # at the depot, full: GRD would observe
    early = diagnose([{**first, "stages": [charge] + first["stages"]}])
    assert 0.0 < early["early_charges"] < 1.0
