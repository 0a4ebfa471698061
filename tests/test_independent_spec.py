"""Replay random action sequences through the package and through tests/independent_spec.py.

The independent model is written from SPEC v1's text only; this file drives both with the same
(mostly masked, some unmasked, out-of-range continuous) actions on every standard test
deployment and compares masks, rewards, applied values, termination/truncation and the end
metrics to 1e-9 relative, and GRD's objective and decisions against an independent GRD.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

import drone_charger_marl as dcm
from baselines.grd import GRDPolicy
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.reward import RewardConfig

sys.path.insert(0, os.path.dirname(__file__))
import independent_spec as ind  # noqa: E402

DRONE, CHARGER = "drone_0", "charger_0"
SEQS_PER_DEPLOYMENT = 8
STYLES = 4
REL, ABS = 1e-9, 1e-12
CASES = {"A": "obs", "B": "chg", "C": "fail", "D": "end", "fail": "fail"}
METRIC_KEYS = (
    "objective",
    "utility",
    "total_time",
    "flight_time",
    "observing_time",
    "charging_time",
    "waiting_time",
    "charging_stops",
    "success",
    "failed",
    "truncated",
    "stages",
)


def close(a: float, b: float) -> bool:
    return math.isclose(float(a), float(b), rel_tol=REL, abs_tol=ABS)


def draw_tau(rng: np.random.Generator) -> float:
    u = rng.random()
    if u < 0.4:
        return float(rng.uniform(4.0, 8.0))
    if u < 0.6:
        return float(rng.uniform(0.0, 12.0))  # often out of [tau_min, tau_max]
    if u < 0.8:
        return float(rng.choice([4.0, 6.0, 7.0, 8.0, 3.999, 8.001]))
    return float(rng.choice([-5.0, 0.0, 50.0, 1e6]))


def draw_tau_c(rng: np.random.Generator) -> float:
    u = rng.random()
    if u < 0.35:
        return float(rng.uniform(0.0, 10.0))
    if u < 0.55:
        return float(rng.choice([100.0, 1e6]))  # clipped to a full charge
    if u < 0.7:
        return 0.0
    if u < 0.85:
        return float(rng.uniform(-3.0, 0.0))
    return float(rng.uniform(0.0, 3.0))


def choose(rng: np.random.Generator, model: ind.SpecEnv, style: int) -> tuple[int, float, int, float]:
    """A random joint action; style 0 observe-biased, 1 balanced, 2 perturbed GRD, 3 dawdling
    (mostly charging, often for 0 time: reaches truncation)."""
    dmask, cmask = model.masks()
    m = model.w.m
    if style == 2 and rng.random() < 0.9:
        act = ind.grd_action(model)
        if act is not None:  # GRD's choice with a random observation time, sometimes charge
            a, tau, ck, tau_c = act
            return a, draw_tau(rng), ck, draw_tau_c(rng) if rng.random() < 0.3 else tau_c
    if rng.random() < (0.1 if style < 3 else 0.0):  # unmasked
        a, ck = int(rng.integers(2)), int(rng.integers(m))
    else:
        allowed = [k for k in (0, 1) if dmask[k]]
        if len(allowed) == 2:
            a = 1 if rng.random() < (0.85, 0.5, 0.5, 0.12)[style] else 0
        elif allowed:
            a = allowed[0]
        else:
            a = int(rng.integers(2))
        cps = [k for k in range(m) if cmask[k]]
        ck = int(rng.choice(cps)) if cps else int(rng.integers(m))
    return a, draw_tau(rng), ck, draw_tau_c(rng)


def to_env(a: int, tau: float, ck: int, tau_c: float) -> dict:
    return {
        DRONE: (a, np.array([tau], np.float32)),
        CHARGER: (ck, np.array([tau_c], np.float32)),
    }


def replay(d, env, actions_fn, stats: dict, xi1_num: float = ind.XI1_NUM, sparse: bool = False) -> None:
    """Step env and the independent model with actions_fn(model) until the end; compare."""
    model = ind.SpecEnv(ind.World.from_deployment(d), xi1_num=xi1_num)
    _, infos = env.reset(seed=0, options={"deployment": d})
    where = d.id
    while True:
        dmask, cmask = model.masks()
        assert list(infos[DRONE]["action_mask"]) == dmask, (where, model.s.stages, "drone mask")
        assert list(infos[CHARGER]["action_mask"]) == cmask, (where, model.s.stages, "charger mask")
        if model.s.terminated or model.s.truncated:
            break
        act = actions_fn(model)
        if act is None:  # GRD gives up: an abandoned trace
            break
        a, tau, ck, tau_c = act
        # Feed both the float32-rounded values the env receives.
        tau32, tauc32 = float(np.float32(tau)), float(np.float32(tau_c))
        _, rew, term, trunc, infos = env.step(to_env(a, tau, ck, tau_c))
        out = model.step(a, tau32, ck, tauc32)
        stats["stages"] += 1
        stats["cases"][out["case"]] = stats["cases"].get(out["case"], 0) + 1
        at = (where, model.s.stages, out["case"])
        if sparse:  # SPEC 5's alternative: the objective at the end, 0 before
            done = out["terminated"] or out["truncated"]
            want_r = model.metrics()["objective"] if done else 0.0
        else:
            want_r = out["reward"]
        assert close(rew[DRONE], want_r), (at, "reward", rew[DRONE], want_r)
        assert rew[CHARGER] == rew[DRONE]
        assert term[DRONE] == out["terminated"] and term[CHARGER] == out["terminated"], (at, "term")
        assert trunc[DRONE] == out["truncated"] and trunc[CHARGER] == out["truncated"], (at, "trunc")
        assert infos[DRONE]["case"] == CASES[out["case"]], (at, infos[DRONE]["case"])
        applied_tau = infos[DRONE]["applied_action"][1]
        applied_tc = infos[CHARGER]["applied_action"][1]
        assert close(applied_tau, out["tau"] or 0.0), (at, "applied tau", applied_tau, out["tau"])
        assert close(applied_tc, out["tau_c"] or 0.0), (at, "applied tau~", applied_tc, out["tau_c"])
        if out["terminated"] or out["truncated"]:
            got = infos[DRONE]["metrics"]
            want = model.metrics()
            for k in METRIC_KEYS:
                assert close(got[k], want[k]), (at, k, got[k], want[k])
            stats["outcome"][
                "success" if want["success"] else ("trunc" if want["truncated"] else "fail")
            ] += 1
    stats["episodes"] += 1


def new_stats() -> dict:
    return {"episodes": 0, "stages": 0, "cases": {}, "outcome": {"success": 0, "fail": 0, "trunc": 0}}


@pytest.mark.parametrize("scenario", dcm.SCENARIOS)
def test_random_sequences_agree(scenario: str) -> None:
    deps = dcm.load_deployments(scenario, "test")
    assert len(deps) == 50
    env = dcm.parallel_env(deployment=deps[0])
    stats = new_stats()
    for di, d in enumerate(deps):
        for seq in range(SEQS_PER_DEPLOYMENT):
            rng = np.random.default_rng([7, dcm.SCENARIOS.index(scenario), di, seq])
            style = seq % STYLES
            replay(d, env, lambda model, rng=rng, style=style: choose(rng, model, style), stats)
    print(scenario, stats)
    assert stats["episodes"] == 50 * SEQS_PER_DEPLOYMENT
    # The sequences reach every kind of stage and every way an episode ends.
    assert {"A", "B", "D"} <= set(stats["cases"])
    assert all(v > 0 for v in stats["outcome"].values()), stats["outcome"]


@pytest.mark.parametrize("scenario", dcm.SCENARIOS)
def test_grd_agrees(scenario: str) -> None:
    deps = dcm.load_deployments(scenario, "test")
    env = dcm.parallel_env(deployment=deps[0])
    stats = new_stats()
    for d in deps:
        world = ind.World.from_deployment(d)
        want, actions = ind.grd_run(world)
        rec = run_episode(GRDPolicy(), d)
        assert close(rec.metrics["objective"], want["objective"]), (d.id, rec.metrics["objective"], want)
        assert rec.metrics["success"] == want["success"], d.id
        # Same decisions, stage by stage (discrete parts; observation times are tau_max).
        got = [(s[DRONE][0], s[CHARGER][0]) for s in rec.stages]
        assert got == [(a, ck) for a, _, ck, _ in actions], d.id
        # The package's env, driven by the independent GRD, agrees on every reward.
        replay(d, env, ind.grd_action, stats)
    print(scenario, stats)


@pytest.mark.parametrize("scenario", dcm.SCENARIOS)
def test_reward_variants_agree(scenario: str) -> None:
    """The table's xi1 = 3 reading and the sparse reward, on one sequence per deployment."""
    deps = dcm.load_deployments(scenario, "test")
    env3 = dcm.parallel_env(deployment=deps[0], reward_config=RewardConfig(xi1_numerator=3.0))
    env_sparse = dcm.parallel_env(deployment=deps[0], reward="sparse")
    stats = new_stats()
    for di, d in enumerate(deps):
        rng = np.random.default_rng([11, dcm.SCENARIOS.index(scenario), di])
        replay(d, env3, lambda model, rng=rng: choose(rng, model, 2), stats, xi1_num=3.0)
        replay(d, env_sparse, lambda model, rng=rng: choose(rng, model, 2), stats, sparse=True)
    print(scenario, stats)
    assert stats["outcome"]["success"] > 0
