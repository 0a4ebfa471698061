"""SPEC 3-5 by hand: each stage rule and each reward case against values computed here.

The hand deployment: depot c0 = (500, 500), c1 = (750, 1000); PoIs p1 = (500, 750),
p2 = (750, 750), p3 = (750, 500) with tau_max 6, 7, 8 (zeta = 6/21, 7/21, 8/21). Drone
flights between consecutive PoIs and depot-p1, p3-depot take 10 time units.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import hand_deployment

from drone_charger_marl.env import DroneChargerParallelEnv
from drone_charger_marl.reward import RewardConfig
from drone_charger_marl.simulator import Simulator

ZETA = [6 / 21, 7 / 21, 8 / 21]
C1 = (750.0, 1000.0)


def t_drone(a, b):
    return math.dist(a, b) / 25.0


def t_charger(a, b):
    return math.dist(a, b) / 10.0


def test_observe_clips_tau_and_pays_case_a(hand):
    sim = Simulator(hand)
    r = sim.step(1, 7.5, 0, 0.0)  # tau 7.5 > tau_max 6 -> 6
    assert r.case == "obs" and r.tau == 6.0
    assert sim.t_d == pytest.approx(16.0, abs=1e-12)
    assert sim.energy == pytest.approx(60 - 10 - 6, abs=1e-12)
    assert sim.utility == pytest.approx(ZETA[0], abs=1e-15)
    # Case A: (i+1) u / t * (tau / t(x, p) + xi1), xi1 = 1 / dt1, dt1 = 10 + t(p1, c0) = 20;
    # de1' = 20 + 6 = 26 <= 60 and de1 = 20 <= 30.
    expected = 1 * ZETA[0] / 16.0 * (6.0 / 10.0 + 1.0 / 20.0)
    assert r.reward == pytest.approx(expected, rel=1e-12)


def test_tau_below_min_is_clipped_up(hand):
    sim = Simulator(hand)
    r = sim.step(1, 0.5, 0, 0.0)
    assert r.tau == 4.0
    assert sim.utility == pytest.approx(ZETA[0] * 4.0 / 6.0, rel=1e-12)


def test_xi1_zero_when_lookahead_energy_short(hand):
    sim = Simulator(hand)
    sim.energy = 30.0  # charger to c1: dt1 = 10 + t(p1, c1) = 24.14, de1' = 30.14 > 30 -> xi1 = 0
    r = sim.step(1, 6.0, 1, 0.0)
    assert r.case == "obs"
    assert r.reward == pytest.approx(1 * ZETA[0] / 16.0 * (6.0 / 10.0), rel=1e-12)


def test_xi1_numerator_is_a_parameter(hand):
    sim = Simulator(hand, RewardConfig(xi1_numerator=3.0))
    r = sim.step(1, 6.0, 0, 0.0)
    assert r.reward == pytest.approx(ZETA[0] / 16.0 * (0.6 + 3.0 / 20.0), rel=1e-12)


def test_rendezvous_waits_for_the_charger_and_clips_charge(hand):
    sim = Simulator(hand)
    sim.step(1, 6.0, 0, 0.0)  # at p1, clock 16, energy 44, charger stayed at c0 (T_c = 0)
    r = sim.step(0, 0.0, 1, 100.0)
    fl = t_drone((500, 750), C1)
    arrive_d = 16.0 + fl
    arrive_c = max(0.0, 16.0) + t_charger((500, 500), C1)
    e_k = 44.0 - fl
    charge = (60.0 - e_k) / 6.0  # clipped to a full battery
    assert arrive_c > arrive_d  # the drone waits, landed
    assert r.case == "chg" and r.charge_time == pytest.approx(charge, rel=1e-12)
    assert sim.waiting_time == pytest.approx(arrive_c - arrive_d, rel=1e-12)
    assert sim.t_d == pytest.approx(arrive_c + charge, rel=1e-12)
    assert sim.t_c == sim.t_d
    assert sim.energy == pytest.approx(60.0, abs=1e-12)
    assert sim.charging_stops == 1 and sim.pos == 1 and sim.cp == 1
    # Case B: de2 = fl < 0.2 * 44 -> pays i u / t * e / e_k * tau~ / dt2,
    # dt2 = max(1, max(fl, t~(c0, c1))) + t(c1, p2).
    # Case B pays 0 here: the flight costs fl = 14.1 >= xi2 * e_x = 8.8.
    assert fl >= 0.2 * 44.0 and r.reward == 0.0


def test_case_b_reward_for_a_close_charging_point():
    near = (520.0, 750.0)
    d = hand_deployment(cps=[(500.0, 500.0), C1, near])
    sim = Simulator(d)
    sim.step(1, 6.0, 0, 0.0)  # at p1: clock 16, energy 44
    r = sim.step(0, 0.0, 2, 2.0)  # below the full-charge clip (60 - 43.2) / 6 = 2.8
    fl = t_drone((500, 750), near)
    ct = t_charger((500, 500), near)
    e_k = 44.0 - fl
    clock = max(16.0 + fl, 16.0 + ct) + 2.0
    assert sim.t_d == pytest.approx(clock, rel=1e-12)
    # i u / t * e / e_k * tau~ / dt2, dt2 = max(1, max(fl, t~(c0, c2))) + t(c2, p2)
    dt2 = max(1.0, max(fl, ct)) + t_drone(near, (750, 750))
    expected = 1 * ZETA[0] / clock * (60.0 / e_k) * (2.0 / dt2)
    assert r.case == "chg" and r.reward == pytest.approx(expected, rel=1e-12)


def test_charger_leaves_at_stage_start_when_drone_observes(hand):
    sim = Simulator(hand)
    sim.step(1, 6.0, 1, 0.0)  # charger heads to c1 while the drone observes p1
    assert sim.cp == 1
    assert sim.t_c == pytest.approx(t_charger((500, 500), C1), rel=1e-12)
    sim.step(1, 7.0, 1, 0.0)  # stays at c1: free time max(T_c, stage start = 16) + 0
    assert sim.t_c == pytest.approx(max(t_charger((500, 500), C1), 16.0), rel=1e-12)
    sim.step(1, 4.0, 0, 0.0)  # back to c0, leaving when it is free
    assert sim.t_c == pytest.approx(2 * t_charger((500, 500), C1), rel=1e-12)


def test_charge_reward_zero_when_flight_is_costly(hand):
    sim = Simulator(hand)
    sim.energy = 30.0  # flight to c1 from depot: t = 20.6 >= 0.2 * 30 -> case B pays 0
    r = sim.step(0, 0.0, 1, 1.0)
    assert t_drone((500, 500), C1) >= 0.2 * 30.0
    assert r.case == "chg" and r.reward == 0.0


def test_depletion_fails_and_penalises(hand):
    sim = Simulator(hand)
    sim.step(1, 6.0, 0, 0.0)  # energy 44, utility nu_1 = 1
    sim.energy = 15.0  # p2 needs 10 + tau (>= 4): 10 + 8 > 15 at tau 7 -> depletion
    r = sim.step(1, 7.0, 0, 0.0)
    assert r.case == "fail" and r.failure == "depletion" and r.terminated
    assert r.reward == pytest.approx(-20.0 * (3 - 1.0), rel=1e-12)
    assert sim.objective == 0.0 and sim.metrics()["success"] is False


def test_case_c_stranded_after_observing():
    # p1 in a far corner, no charging point near it, p2 far from p1.
    d = hand_deployment(pois=[(990.0, 990.0), (990.0, 10.0)], cps=[(500.0, 500.0)], tau_max=[8.0, 8.0])
    sim = Simulator(d)
    r = sim.step(1, 8.0, 0, 0.0)
    fl = t_drone((500, 500), (990, 990))
    left = 60.0 - fl - 8.0
    assert left < fl and left < t_drone((990, 990), (990, 10)) + 4.0
    assert r.case == "fail" and r.failure == "stranded"
    nu = 1.0
    assert r.reward == pytest.approx(-20.0 * (2 - nu), rel=1e-12)


def test_truncation_after_3_n_plus_1_stages(hand):
    sim = Simulator(hand)
    for k in range(3 * (3 + 1)):
        r = sim.step(0, 0.0, 0, 0.0)  # idle rendezvous at the depot
        assert r.truncated == (k == 11) and not r.terminated
    assert sim.truncated and sim.objective == 0.0


def test_success_pays_case_d_and_splits_time(hand):
    sim = Simulator(hand)
    for _ in range(3):
        sim.step(1, 4.0, 0, 0.0)  # tau_min everywhere: nu = 4/6, 4/7, 4/8
    r = sim.step(1, 123.0, 0, 0.0)  # all done: fly home, tau ignored
    assert r.case == "end" and r.terminated and sim.success
    total = 10 * 4 + 3 * 4
    utility = ZETA[0] * 4 / 6 + ZETA[1] * 4 / 7 + ZETA[2] * 4 / 8
    assert sim.t_d == pytest.approx(total, rel=1e-12)
    assert r.reward == pytest.approx(40.0 * utility / total, rel=1e-12)
    m = sim.metrics()
    assert m["objective"] == pytest.approx(utility / total, rel=1e-12)
    split = m["flight_time"] + m["observing_time"] + m["charging_time"] + m["waiting_time"]
    assert split == pytest.approx(m["total_time"], rel=1e-12)
    assert m["charging_stops"] == 0 and m["utility"] == pytest.approx(utility, rel=1e-12)


def test_sparse_reward_pays_objective_only_at_success(hand):
    sim = Simulator(hand, RewardConfig(kind="sparse"))
    rewards = [sim.step(1, 4.0, 0, 0.0).reward for _ in range(3)]
    assert rewards == [0.0, 0.0, 0.0]
    assert sim.step(1, 0.0, 0, 0.0).reward == pytest.approx(sim.objective, rel=1e-12)


def test_masks_follow_energy(hand):
    env = DroneChargerParallelEnv(deployment=hand)
    _, infos = env.reset(seed=0)
    assert infos["drone_0"]["action_mask"].tolist() == [1, 1]
    assert infos["charger_0"]["action_mask"].tolist() == [1, 1]
    env.sim.energy = 12.0  # p1 needs 10 + 4 = 14 > 12; c1 needs 20.6 > 12; c0 needs 0
    infos = env._infos(None)
    assert infos["drone_0"]["action_mask"].tolist() == [1, 0]
    assert infos["charger_0"]["action_mask"].tolist() == [1, 0]


def test_unmasked_choice_runs_and_fails_cleanly(hand):
    env = DroneChargerParallelEnv(deployment=hand)
    env.reset(seed=0)
    env.sim.energy = 12.0
    _, rew, term, _, infos = env.step(
        {"drone_0": (1, np.array([6.0], np.float32)), "charger_0": (0, np.array([0.0], np.float32))}
    )
    assert term["drone_0"] and infos["drone_0"]["metrics"]["failure"] == "depletion"
    assert env.agents == []
