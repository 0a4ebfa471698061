"""experiments/route_vs_grd.py: GRD's own schedule is never early and observes fully; a charge made
while GRD's test passes counts as early, and one away from c*(p_{i+1}) as a detour."""

from __future__ import annotations

import numpy as np

from baselines.grd import GRDPolicy, nearest_cp
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.simulator import Simulator
from drone_charger_marl.standard_set import load_deployments
from experiments.route_vs_grd import diagnose


def test_grd_is_never_early_and_observes_fully() -> None:
    deployments = load_deployments("SA2", "test")[:3]
    found = diagnose([run_episode(GRDPolicy(), d).to_dict() for d in deployments])
    assert found["early_charges"] == 0.0 and found["tau_over_tau_max"] == 1.0
    assert 0.5 < found["charges_at_nearest_to_next"] <= 1.0


def test_a_charge_far_from_the_next_poi_is_early_and_a_detour() -> None:
    d = load_deployments("SR2", "test")[0]
    sim = Simulator(d)
    sim.reset()
    t, first = sim.t_drone, sim.m  # p_1's node
    far = int(np.argmax([t[0][k] + t[k][first] for k in range(sim.m)]))
    assert far != nearest_cp(sim, first)
    episode = {"deployment_id": d.id, "stages": [{"drone_0": [0, 0.0], "charger_0": [far, 0.0]}]}
    found = diagnose([episode])
    assert found["early_charges"] == 1.0  # a full battery at the start: GRD observes
    assert found["charges_at_nearest_to_next"] == 0.0
    expected = t[0][far] + t[far][first] - t[0][nearest_cp(sim, first)] - t[nearest_cp(sim, first)][first]
    assert found["detour_per_episode"] == expected > 0
