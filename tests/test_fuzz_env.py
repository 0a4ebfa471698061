"""Fuzz of valid play (issue 33, item 7): random well-formed actions on all 8 scenarios, standard and
generated deployments, both rewards, respecting the masks sometimes and ignoring them otherwise,
with edge times (0, tau_min, the Box maxima, negative, 1e308, subnormal) and every accepted action
form. After each stage: energy in [0, e], both clocks non-decreasing, observations in their space,
masks consistent with the state, applied times clipped as SPEC 3 says. After each episode: the
metrics agree with a recomputation from the trace and with the leaderboard's replay
(``episodes.replay_stages``), and replaying the applied actions through a fresh env gives identical
observations, rewards, infos and metrics. The same fuzz seed gives the same run, bit for bit; and
``JointVectorEnv`` matches single ``JointEnv``s fed the same edge values.

CI runs ~2,000 stages (``test_fuzz_*_short``); ``-m slow`` runs >= 100,000
(``test_fuzz_100k_stages``). numpy Generators with fixed seeds (counts are exact); one hypothesis
test draws whole episodes.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drone_charger_marl import constants as C
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.env import CHARGER, DRONE, DroneChargerParallelEnv
from drone_charger_marl.episodes import replay_stages
from drone_charger_marl.generation import generate_deployment
from drone_charger_marl.joint import JointEnv, stage_as_joint
from drone_charger_marl.simulator import METRIC_KEYS
from drone_charger_marl.standard_set import load_deployments
from drone_charger_marl.vector import JointVectorEnv

FUZZ_SEED = 33_007
GENERATED_SEED0 = 7_000_000
"""Seeds of the generated deployments: far from the standard set's (100,000 to 810,049)."""
TIME_EDGES = (0.0, 4.0, 6.0, 8.0, 10.0, -1.0, -1e308, 1e6, 1e308, 5e-324, 2.0**-1074, 10**300)


def fuzz_deployments(standard: int, generated: int) -> dict[str, list[Deployment]]:
    """Per scenario: ``standard`` test + ``standard`` train deployments and ``generated`` fresh ones."""
    out = {}
    for k, scenario in enumerate(C.SCENARIOS):
        kind, n, m = C.SCENARIO_SIZES[scenario]
        deps = load_deployments(scenario, "test")[:standard] + load_deployments(scenario, "train")[:standard]
        deps += [
            generate_deployment(kind, n, m, seed=GENERATED_SEED0 + 1000 * k + j) for j in range(generated)
        ]
        out[scenario] = deps
    return out


# ---------------------------------------------------------------------------------- actions
def draw_time(rng: np.random.Generator, high: float) -> float:
    if rng.random() < 0.4:
        return float(TIME_EDGES[int(rng.integers(len(TIME_EDGES)))])
    return float(rng.uniform(-2.0, high + 2.0))


def dress(rng: np.random.Generator, disc: int, t: float) -> Any:
    """One of the accepted forms of the hybrid action (disc, t)."""
    form = int(rng.integers(7))
    if form == 0:
        return (disc, t)
    if form == 1:
        return [np.int64(disc), np.float64(t)]
    if form == 2:
        return (disc, np.array([t]))
    if form == 3:
        return (np.array(disc), t)
    if form == 4:
        return (np.uint8(disc), [t])
    if form == 5 and t == int(t) and abs(t) < 2**62:
        return np.array([disc, int(t)])  # a (2,) integer array
    return (int(disc), float(t))


def careful(env: DroneChargerParallelEnv, rng: np.random.Generator) -> tuple[int, float, int, float]:
    """A move that keeps the episode going when it can: observe p_{i+1} for as long as still leaves
    energy to reach a charging point afterwards (exactly: the energy can end at 0), else fly to
    the reachable charging point nearest p_{i+1} and charge for an edge time (full or beyond)."""
    sim = env.sim
    td, nxt, m = sim.t_drone, sim.next_node(), sim.m
    charge_time = float(rng.choice([10.0, 1e308, 1e6]))
    if sim.done < sim.n:
        i = sim.done
        spare = (
            sim.energy - sim.gamma_f * (td[sim.pos][nxt] + min(td[nxt][:m])) - sim.gamma_o * sim.tau_min[i]
        )
        if spare >= 0.0 and sim.gamma_o > 0.0:
            return (
                1,
                min(sim.tau_max[i], sim.tau_min[i] + spare / sim.gamma_o),
                int(rng.integers(m)),
                charge_time,
            )
    elif sim.can_observe():
        return 1, 0.0, 0, 0.0
    reachable = np.flatnonzero(sim.reachable_cps()).tolist()
    if not reachable:  # no charging point in reach: the mask allows observing (for tau_min) only
        return 1, 0.0, int(rng.integers(m)), charge_time
    return 0, 0.0, min(reachable, key=lambda c: td[c][nxt]), charge_time


@dataclass
class Policy:
    """Random valid actions: with probability ``follow`` the masks are respected (the time tau_min
    half of those times, so the stage cannot deplete), of which ``careful`` play a ``careful`` move
    (long episodes, successes); else anything in range."""

    rng: np.random.Generator
    follow: float
    careful: float = 0.0

    def act(self, env: DroneChargerParallelEnv, infos: dict) -> tuple[dict[str, Any], tuple, bool]:
        rng, m = self.rng, env.m
        dmask, cmask = infos[DRONE]["action_mask"], infos[CHARGER]["action_mask"]
        tau, tau_c = draw_time(rng, 8.0), draw_time(rng, 10.0)
        a, ck = int(rng.integers(2)), int(rng.integers(m))
        safe = False
        if rng.random() < self.follow * self.careful:
            a, tau, ck, tau_c = careful(env, rng)
            safe = True
        elif rng.random() < self.follow:
            allowed = [x for x in (0, 1) if dmask[x]]
            a = allowed[int(rng.integers(len(allowed)))]
            if a == 0:
                ck = int(rng.choice(np.flatnonzero(cmask)))
                safe = True
            elif rng.random() < 0.5:
                tau, safe = float(rng.choice([-1.0, 0.0, 4.0])), True
        raw = (a, tau, ck, tau_c)
        return {DRONE: dress(rng, a, tau), CHARGER: dress(rng, ck, tau_c)}, raw, safe


# ---------------------------------------------------------------------------------- checks
@dataclass
class Episode:
    deployment: Deployment
    seed: int
    actions: list[dict[str, Any]] = field(default_factory=list)
    applied: list[dict[str, list]] = field(default_factory=list)
    steps: list[tuple] = field(default_factory=list)
    """(obs, reward, term, trunc, case, drone mask, charger mask) per stage."""
    metrics: dict[str, Any] = field(default_factory=dict)
    digest: str = ""


def same(x: Any, y: Any) -> bool:
    """Equal, a NaN equal to a NaN (so a NaN would show as a failed finiteness check, not here)."""
    return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))


def check_stage(env: DroneChargerParallelEnv, prev: tuple, raw: tuple, safe: bool, out: tuple) -> None:
    """The invariants of one stage."""
    sim, d = env.sim, env.deployment
    obs, rewards, terms, truncs, infos = out
    p = d.params
    assert 0.0 <= sim.energy <= p.capacity, sim.energy
    assert 0.0 <= obs[DRONE][2] <= 1.0
    t_d, t_c, done_before, energy_before, pos_before = prev
    assert sim.t_d >= t_d and sim.t_c >= t_c, (t_d, sim.t_d, t_c, sim.t_c)
    assert env.observation_space(DRONE).contains(obs[DRONE]), obs[DRONE]
    assert np.array_equal(obs[DRONE], obs[CHARGER]) and np.array_equal(obs[DRONE], env.state())
    assert same(rewards[DRONE], rewards[CHARGER])
    assert math.isfinite(rewards[DRONE]), rewards
    term, trunc = terms[DRONE], truncs[DRONE]
    assert terms[CHARGER] == term and truncs[CHARGER] == trunc and not (term and trunc)
    di, ci = infos[DRONE], infos[CHARGER]
    dmask, cmask = di["action_mask"], ci["action_mask"]
    assert dmask.dtype == cmask.dtype == np.int8 and dmask.shape == (2,) and cmask.shape == (env.m,)
    assert dmask[0] == int(cmask.any()) and dmask[1] == int(sim.can_observe())
    a, tau, ck, tau_c = raw
    (ga, gtau), (gck, gtc) = di["applied_action"], ci["applied_action"]
    assert (ga, gck) == (a, ck)
    case = di["case"]
    if a == 1 and done_before < d.n:
        lo, hi = d.tau_min[done_before], d.tau_max[done_before]
        assert gtau == min(max(tau, lo), hi)
        assert gtc == 0.0
    else:
        assert gtau == 0.0
    if a == 0 and case == "chg":
        assert 0.0 <= gtc <= p.max_charge_time and gtc <= max(tau_c, 0.0)
    if case == "fail":
        assert term and sim.failure in ("depletion", "stranded")
        if sim.failure == "depletion":  # the move was not executed
            assert (sim.energy, sim.t_d, sim.pos) == (energy_before, t_d, pos_before)
            assert not safe, "a stage within the masks (tau <= tau_min) depleted the battery"
    assert (term or trunc) == (env.agents == []) == ("metrics" in di)


def check_metrics(ep: Episode, env: DroneChargerParallelEnv) -> None:
    d, met, sim = ep.deployment, ep.metrics, env.sim
    assert set(METRIC_KEYS) <= set(met) and met["deployment_id"] == d.id
    cases = [s[4] for s in ep.steps]
    assert met["stages"] == len(ep.steps) == sim.stage
    assert met["success"] == (cases[-1] == "end") and met["failed"] == (cases[-1] == "fail")
    assert met["truncated"] == ep.steps[-1][3] and met["failure"] == sim.failure
    assert met["charging_stops"] == cases.count("chg") + (
        1 if cases[-1] == "fail" and ep.applied[-1][DRONE][0] == 0 and sim.failure == "stranded" else 0
    )
    split = met["flight_time"] + met["observing_time"] + met["charging_time"] + met["waiting_time"]
    assert split == pytest.approx(met["total_time"], rel=1e-12, abs=1e-9)
    observed = [s[DRONE][1] for s, c in zip(ep.applied, cases, strict=True) if c == "obs"]
    if cases[-1] == "fail" and ep.applied[-1][DRONE][0] == 1 and sim.failure == "stranded":
        observed.append(ep.applied[-1][DRONE][1])  # observed, then found stranded
    assert len(observed) == sim.done
    utility = sum(z * min(t / hi, 1.0) for z, t, hi in zip(d.zeta, observed, d.tau_max, strict=False))
    assert (
        met["utility"] == pytest.approx(utility, rel=1e-12, abs=1e-15)
        and 0.0 <= met["utility"] <= 1.0 + 1e-12
    ), met["utility"]
    assert met["observing_time"] == pytest.approx(sum(observed), rel=1e-12, abs=1e-12)
    objective = met["utility"] / met["total_time"] if met["success"] else 0.0
    assert met["objective"] == objective
    # the leaderboard's verification: replay the applied trace on the reference simulator
    replayed = replay_stages(d, ep.applied)
    assert {k: replayed[k] for k in (*METRIC_KEYS, "failure")} == {
        k: met[k] for k in (*METRIC_KEYS, "failure")
    }


def check_replay(ep: Episode, reward: str) -> None:
    """The applied actions through a fresh env on the same deployment: identical everything."""
    env = DroneChargerParallelEnv(deployment=ep.deployment, reward=reward)
    obs, infos = env.reset(seed=ep.seed)
    for k, (applied, want) in enumerate(zip(ep.applied, ep.steps, strict=True)):
        acts = {DRONE: tuple(applied[DRONE]), CHARGER: tuple(applied[CHARGER])}
        obs, rewards, terms, truncs, infos = env.step(acts)
        got = (obs[DRONE], rewards[DRONE], terms[DRONE], truncs[DRONE], infos[DRONE]["case"])
        assert np.array_equal(got[0], want[0]) and same(got[1], want[1]) and got[2:] == want[2:5], (
            f"stage {k}"
        )
        assert np.array_equal(infos[DRONE]["action_mask"], want[5])
        assert np.array_equal(infos[CHARGER]["action_mask"], want[6])
    assert env.agents == [] and infos[DRONE]["metrics"] == ep.metrics


# ---------------------------------------------------------------------------------- driver
@dataclass
class FuzzReport:
    stages: int = 0
    episodes: int = 0
    outcomes: dict[str, int] = field(default_factory=dict)
    digests: list[str] = field(default_factory=list)


def episodes(
    seed: int, deps: dict[str, list[Deployment]]
) -> Iterator[tuple[DroneChargerParallelEnv, str, Policy]]:
    """An endless, seeded stream of (env, reward kind, policy): scenario, reward and mask-following
    drawn per episode; one env per (scenario, reward), reused, so its cached simulators are too."""
    rng = np.random.default_rng(seed)
    envs = {
        (s, r): DroneChargerParallelEnv(deployments=deps[s], reward=r)
        for s in deps
        for r in ("paper", "sparse")
    }
    keys = sorted(envs)
    while True:
        key = keys[int(rng.integers(len(keys)))]
        yield (
            envs[key],
            key[1],
            Policy(
                np.random.default_rng(rng.integers(2**63)),
                follow=float(rng.choice([0.0, 0.5, 0.9, 1.0])),
                careful=float(rng.choice([0.0, 0.5, 0.9, 0.98])),
            ),
        )


def play(
    env: DroneChargerParallelEnv, policy: Policy, reward: str, seed: int, options: Any = None
) -> Episode:
    """One episode of ``policy`` from ``env.reset(seed=seed, options=options)``, every stage checked,
    then its metrics and its replay; ``Episode.digest`` hashes its observations and rewards."""
    obs, infos = env.reset(seed=seed, options=options)
    reset_seed = int(seed)
    ep = Episode(env.deployment, reset_seed)
    h = hashlib.sha256(ep.deployment.id.encode())
    while env.agents:
        sim = env.sim
        prev = (sim.t_d, sim.t_c, sim.done, sim.energy, sim.pos)
        actions, raw, safe = policy.act(env, infos)
        out = env.step(actions)
        check_stage(env, prev, raw, safe, out)
        obs, rewards, terms, truncs, infos = out
        ep.actions.append(actions)
        ep.applied.append(
            {
                a: [int(infos[a]["applied_action"][0]), float(infos[a]["applied_action"][1])]
                for a in (DRONE, CHARGER)
            }
        )
        ep.steps.append(
            (
                obs[DRONE],
                rewards[DRONE],
                terms[DRONE],
                truncs[DRONE],
                infos[DRONE]["case"],
                infos[DRONE]["action_mask"],
                infos[CHARGER]["action_mask"],
            )
        )
        h.update(obs[DRONE].tobytes())
        h.update(np.float64(rewards[DRONE]).tobytes())
    ep.metrics = infos[DRONE]["metrics"]
    check_metrics(ep, env)
    check_replay(ep, reward)
    ep.digest = h.hexdigest()
    return ep


def run_fuzz(seed: int, min_stages: int, deps: dict[str, list[Deployment]]) -> FuzzReport:
    """Episodes from ``episodes(seed, deps)`` until ``min_stages`` stages were played and checked."""
    report = FuzzReport()
    rng = np.random.default_rng(seed + 1)
    for env, reward, policy in episodes(seed, deps):
        if report.stages >= min_stages:
            return report
        reset_seed = int(rng.integers(2**32))
        pick = rng.random()
        options = None
        if pick < 0.3:  # choose the deployment by option: the object, or a standard one's id
            d = env.deployments[int(rng.integers(len(env.deployments)))]
            by_id = d.seed is not None and "/seed/" not in d.id and rng.random() < 0.5
            options = {"deployment": d.id if by_id else d}
        seed_arg = np.uint32(reset_seed) if 0.3 <= pick < 0.6 else reset_seed  # numpy seeds too
        ep = play(env, policy, reward, seed_arg, options)
        report.stages += len(ep.steps)
        report.episodes += 1
        outcome = "success" if ep.metrics["success"] else ep.metrics["failure"] or "truncated"
        report.outcomes[outcome] = report.outcomes.get(outcome, 0) + 1
        report.digests.append(ep.digest)
    raise AssertionError("unreachable")


def run_vector_fuzz(seed: int, steps: int, deps: dict[str, list[Deployment]], num_envs: int = 4) -> int:
    """``JointVectorEnv`` against ``num_envs`` ``JointEnv``s (env i seeded seed + i, NEXT_STEP
    autoreset by hand) on the same random joint actions with edge times: identical in every output."""
    rng = np.random.default_rng(seed)
    done = 0
    for scenario in deps:
        vec = JointVectorEnv(num_envs=num_envs, deployments=deps[scenario])
        singles = [JointEnv(deployments=deps[scenario]) for _ in range(num_envs)]
        obs, info = vec.reset(seed=seed)
        for i, env in enumerate(singles):
            o, inf = env.reset(seed=seed + i)
            assert np.array_equal(obs[i], o) and np.array_equal(info["action_mask"][i], inf["action_mask"])
        ended = np.zeros(num_envs, bool)
        m = vec.m
        for _ in range(steps // len(deps)):
            mask = vec.action_masks()
            a_dis = rng.integers(2 * m, size=num_envs)
            follow = rng.random(num_envs) < 0.7
            for i in np.flatnonzero(follow & (mask.sum(axis=1) > 0)):
                a_dis[i] = rng.choice(np.flatnonzero(mask[i]))
            t = np.array([draw_time(rng, 10.0) for _ in range(num_envs)])
            obs, reward, term, trunc, info = vec.step((a_dis, t))
            for i, env in enumerate(singles):
                if ended[i]:
                    o, inf = env.reset()
                    r, te, tr = 0.0, False, False
                else:
                    o, r, te, tr, inf = env.step((int(a_dis[i]), float(t[i])))
                assert np.array_equal(obs[i], o) and same(float(reward[i]), float(r))
                assert term[i] == te and trunc[i] == tr
                assert np.array_equal(info["action_mask"][i], inf["action_mask"])
                if te or tr:
                    assert info["_metrics"][i]
                    for k in METRIC_KEYS:
                        assert info["metrics"][k][i] == inf["metrics"][k], k
                    assert info["metrics"]["failure"][i] == inf["metrics"]["failure"]
                done += 1
            ended = term | trunc
    return done


# ---------------------------------------------------------------------------------- tests
SHORT_DEPS = fuzz_deployments(standard=1, generated=1)


def test_fuzz_short():
    report = run_fuzz(FUZZ_SEED, 2_000, SHORT_DEPS)
    assert report.stages >= 2_000 and len(report.outcomes) >= 3, report.outcomes
    assert report.outcomes.get("success", 0) > 0 and report.outcomes.get("depletion", 0) > 0


def test_fuzz_same_seed_same_run_short():
    a = run_fuzz(FUZZ_SEED + 1, 300, SHORT_DEPS)
    b = run_fuzz(FUZZ_SEED + 1, 300, SHORT_DEPS)
    c = run_fuzz(FUZZ_SEED + 2, 300, SHORT_DEPS)
    assert a.digests == b.digests and a.stages == b.stages
    assert a.digests != c.digests


def test_fuzz_vector_env_matches_single_envs_short():
    assert run_vector_fuzz(FUZZ_SEED, 160, SHORT_DEPS) >= 600


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    follow=st.sampled_from([0.0, 0.5, 1.0]),
    careful=st.sampled_from([0.0, 0.9]),
    scenario=st.sampled_from(C.SCENARIOS),
    reward=st.sampled_from(["paper", "sparse"]),
)
def test_fuzz_one_episode_hypothesis(seed, follow, careful, scenario, reward):
    env = DroneChargerParallelEnv(deployments=SHORT_DEPS[scenario], reward=reward)
    play(env, Policy(np.random.default_rng(seed), follow, careful), reward, seed)


OVERFLOW_TRACE = [  # found by the fuzz on SR2/train/000: observe so as to arrive at the depot empty,
    ((1, 7.0), (6, 0.0)),  # charge for 5e-324 (energy 6 x 5e-324 = 3e-323), then charge again:
    ((1, 4.0), (6, 0.0)),  # Case B pays eff x (capacity / e_k) x ..., and 60 / 3e-323 is inf
    ((1, 5.533711098539847), (3, 0.0)),
    ((0, 0.0), (0, 5e-324)),
    ((0, 0.0), (0, 10.0)),
]


def test_case_b_reward_stays_finite_at_a_subnormal_arrival_energy():
    """Found by the fuzz: charging at 3e-323 energy made e / e_k infinite (reward.ARRIVAL_ENERGY_FLOOR)."""
    env = DroneChargerParallelEnv(deployment="SR2/train/000")
    env.reset(seed=0)
    vec = JointVectorEnv(num_envs=1, deployment="SR2/train/000")
    vec.reset(seed=0)
    for drone, charger in OVERFLOW_TRACE:
        _, rewards, _, _, infos = env.step({DRONE: drone, CHARGER: charger})
        joint = stage_as_joint(drone[0], drone[1], charger[0], charger[1], env.m)
        _, vec_reward, *_ = vec.step((np.array([joint[0]]), np.array([joint[1]])))
        if env.sim.stage == 4 and env.sim.energy != 3e-323:  # the trace no longer reaches the case
            raise RuntimeError(f"energy after stage 4 is {env.sim.energy}, not 3e-323")
    if infos[DRONE]["case"] != "chg" or env.sim.energy != 60.0:
        raise RuntimeError("the last stage is no longer a full charge")
    assert math.isfinite(rewards[DRONE]) and math.isfinite(vec_reward[0])


@pytest.mark.slow
def test_fuzz_100k_stages():
    import time

    deps = fuzz_deployments(standard=3, generated=3)
    start = time.perf_counter()
    report = run_fuzz(FUZZ_SEED, 100_000, deps)
    vector_stages = run_vector_fuzz(FUZZ_SEED, 4_000, deps)
    again = run_fuzz(FUZZ_SEED, 5_000, deps)  # same seed: the same episodes, bit for bit
    elapsed = time.perf_counter() - start
    assert report.stages >= 100_000
    assert again.digests == report.digests[: len(again.digests)]
    assert {"success", "depletion", "stranded", "truncated"} <= set(report.outcomes), report.outcomes
    print(
        f"\nfuzz: {report.stages} stages in {report.episodes} episodes {report.outcomes}; "
        f"vector cross-check {vector_stages} env-stages; "
        f"{elapsed:.1f} s"
    )
