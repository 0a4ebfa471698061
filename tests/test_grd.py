"""GRD (SPEC 6): each rule on the hand deployment, and the whole standard set."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import hand_deployment

import drone_charger_marl as dcm
from baselines.grd import GRDPolicy, grd_decision, nearest_cp
from drone_charger_marl.episodes import replay_stages, run_episode
from drone_charger_marl.simulator import Simulator


def test_rule_1_observes_for_tau_max_and_charger_stays(hand):
    sim = Simulator(hand)
    assert grd_decision(sim) == (1, 0, False)  # 10 + 6 + t(p1, c0) = 26 <= 60
    env = dcm.parallel_env(deployment=hand)
    obs, infos = env.reset()
    policy = GRDPolicy()
    policy.reset(env)
    act = policy.act(obs, infos)
    assert act["drone_0"][0] == 1 and float(act["drone_0"][1][0]) == 6.0 and act["charger_0"][0] == 0


def test_rule_2_goes_to_the_charging_point_nearest_the_next_poi():
    near_p2 = (760.0, 760.0)
    sim = Simulator(hand_deployment(cps=[(500.0, 500.0), near_p2]))
    sim.step(1, 6.0, 0, 0.0)  # at p1, energy 44
    sim.energy = 15.0  # p2 needs 10 + 7 + t(p2, c1) = 17.6 > 15; c1 (10.4) is reachable
    assert nearest_cp(sim, sim.m + 1) == 1
    assert grd_decision(sim) == (0, 1, True)


def test_rule_3_nearest_other_reachable_point_when_already_at_c_star():
    sim = Simulator(hand_deployment(cps=[(500.0, 500.0), (520.0, 760.0), (500.0, 700.0)]))
    sim.step(1, 6.0, 0, 0.0)  # p1 = (500, 750)
    sim.step(0, 0.0, 1, 0.0)  # at c1 = c*(p2)? no: c*(p2=(750,750)) is c1 (dist 230)
    assert nearest_cp(sim, sim.m + 1) == 1 and sim.pos == 1
    sim.energy = 5.0  # cannot observe p2 from c1; c1 is where the drone is -> rule 3
    a, ck, full = grd_decision(sim)
    assert (a, ck, full) == (0, 2, True)  # c2 is 2.4 time units away, c0 10.4


def test_rule_4_gives_up():
    sim = Simulator(hand_deployment(cps=[(500.0, 500.0)]))
    sim.step(1, 6.0, 0, 0.0)
    sim.energy = 5.0  # p2 out of reach, depot (10) out of reach
    assert grd_decision(sim) is None


def test_nearest_cp_ties_go_to_the_lower_index():
    sim = Simulator(hand_deployment(cps=[(500.0, 500.0), (500.0, 1000.0)]))  # both 250 from p1
    assert nearest_cp(sim, sim.m) == 0


def test_grd_on_the_standard_set_is_deterministic_and_replays():
    fails = {}
    for s in dcm.SCENARIOS:
        for d in dcm.load_deployments(s, "test"):
            rec = run_episode(GRDPolicy(), d)
            again = run_episode(GRDPolicy(), d)
            assert rec.stages == again.stages and rec.metrics == again.metrics
            assert replay_stages(d, rec.stages) == rec.metrics
            if not rec.metrics["success"]:
                fails[d.id] = rec.metrics["failure"] or "truncated"
            else:
                assert rec.metrics["objective"] > 0
    # GRD succeeds on almost all of the standard test set; its failures are loops it cannot
    # leave (truncation) or rule 4, never a depletion (it always keeps a way to a charger).
    assert len(fails) <= 10, fails
    assert all(v in ("truncated", "abandoned") for v in fails.values()), fails
    print(f"GRD fails on {len(fails)} of 400 standard test deployments: {sorted(fails)}")


def test_grd_charges_full():
    d = dcm.load_deployments("SA2", "test")[0]
    env = dcm.parallel_env(deployment=d)
    rec = run_episode(GRDPolicy(), d, env=env)
    charges = [s for s in rec.stages if s["drone_0"][0] == 0]
    assert charges, "SA2 needs charging"
    sim = Simulator(d)
    for s in rec.stages:
        before = sim.energy
        sim.step(s["drone_0"][0], s["drone_0"][1], s["charger_0"][0], s["charger_0"][1])
        if s["drone_0"][0] == 0:
            assert sim.energy == pytest.approx(sim.capacity, abs=1e-9), before
    assert np.isclose(sim.objective, rec.metrics["objective"])
