"""Hostile inputs to the env side (issue 33, items 6-7): every view of the env (the PettingZoo
ParallelEnv and its AEC view, the three Gymnasium ids, the native vector envs, the SB3 VecEnv),
``Deployment`` and ``PhysicalParams`` refuse malformed input with the package's own error class and a
one-line message naming the field, a refused action changes nothing, and each valid variant of a
form (numpy scalars, arrays, lists, clipped times) does what its canonical form does.

The cases in ``tests/test_hostile_inputs.py`` (item 6) are not repeated here; ``tests/test_fuzz_env.py``
fuzzes valid play.
"""

from __future__ import annotations

import collections
import copy
import dataclasses
import decimal
import fractions
import json
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import drone_charger_marl as dcm
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.drone_charger_v1 import env as aec_env
from drone_charger_marl.env import CHARGER, DRONE, DroneChargerParallelEnv
from drone_charger_marl.errors import (
    ConfigError,
    DeploymentError,
    DroneChargerError,
    InvalidActionError,
    InvalidActionTypeError,
    UnknownNameError,
)
from drone_charger_marl.joint import DiscreteJointActions, JointEnv
from drone_charger_marl.params import PhysicalParams
from drone_charger_marl.reward import RewardConfig
from drone_charger_marl.sb3_vec import SB3JointVecEnv
from drone_charger_marl.standard_set import get_deployment, load_deployments
from drone_charger_marl.vector import (
    MAX_NUM_ENVS,
    JointBoxVectorEnv,
    JointDiscreteVectorEnv,
    JointVectorEnv,
    ParallelVectorEnv,
)

DEP = "SA1/test/000"  # n = 10, m = 4
M = 4
HUGE = 10**400  # a Python int beyond every float
NAN, INF = float("nan"), float("inf")


def one_line(e: BaseException) -> str:
    text = str(e)
    assert text and "\n" not in text and "\r" not in text, text
    return text


def refuses(call: Callable[[], Any], cls: type[Exception], *fields: str) -> str:
    """``call()`` raises exactly ``cls`` (not a subclass, not a sibling), in one line naming ``fields``."""
    with pytest.raises(DroneChargerError) as info:
        call()
    assert type(info.value) is cls, f"{type(info.value).__name__}: {info.value}"
    text = one_line(info.value)
    for field in fields:
        assert field in text, (field, text)
    return text


def snapshot(sim: Any) -> tuple:
    """Everything a stage changes in the reference simulator."""
    return (
        sim.stage,
        sim.done,
        sim.pos,
        sim.cp,
        sim.energy,
        sim.t_d,
        sim.t_c,
        sim.utility,
        sim.finished,
        tuple(sim.drone_path),
        tuple(sim.charger_path),
    )


def parallel(dep: str = DEP) -> DroneChargerParallelEnv:
    env = DroneChargerParallelEnv(deployment=dep)
    env.reset(seed=0)
    return env


def infeasible() -> Deployment:
    """A deployment the feasibility test refuses, never marked checked (built in Python)."""
    d = load_deployments("SA1", "test")[0]
    fields = {f.name: getattr(d, f.name) for f in dataclasses.fields(d)}
    fields.update(id="custom/infeasible", params=dataclasses.replace(d.params, capacity=1.0))
    return Deployment(**fields)


Hybrid = collections.namedtuple("Hybrid", "discrete continuous")
OK_DRONE = (1, 6.0)
OK_CHARGER = (0, 0.0)


# ================================================================ ParallelEnv: one agent's action
# (id, action builder given the discrete size k, error class, which part the message names)
AGENT_ACTION_CASES: list[tuple[str, Callable[[int], Any], type[Exception], str]] = [
    # discrete part: types
    ("disc-True", lambda k: (True, 5.0), InvalidActionTypeError, "discrete"),
    ("disc-False", lambda k: (False, 5.0), InvalidActionTypeError, "discrete"),
    ("disc-np.bool_", lambda k: (np.bool_(True), 5.0), InvalidActionTypeError, "discrete"),
    ("disc-float-0.0", lambda k: (0.0, 5.0), InvalidActionTypeError, "discrete"),
    ("disc-np.float64", lambda k: (np.float64(1), 5.0), InvalidActionTypeError, "discrete"),
    ("disc-str", lambda k: ("1", 5.0), InvalidActionTypeError, "discrete"),
    ("disc-None", lambda k: (None, 5.0), InvalidActionTypeError, "discrete"),
    ("disc-list", lambda k: ([1], 5.0), InvalidActionTypeError, "discrete"),
    ("disc-nested-tuple", lambda k: ((1,), 5.0), InvalidActionTypeError, "discrete"),
    ("disc-float-array", lambda k: (np.array([1.0]), 5.0), InvalidActionTypeError, "discrete"),
    ("disc-bool-array", lambda k: (np.array([True]), 5.0), InvalidActionTypeError, "discrete"),
    ("disc-int-array-2", lambda k: (np.array([1, 0]), 5.0), InvalidActionTypeError, "discrete"),
    ("disc-complex", lambda k: (1j, 5.0), InvalidActionTypeError, "discrete"),
    ("disc-Fraction", lambda k: (fractions.Fraction(1), 5.0), InvalidActionTypeError, "discrete"),
    # discrete part: range
    ("disc-k", lambda k: (k, 5.0), InvalidActionError, "discrete"),
    ("disc-minus-1", lambda k: (-1, 5.0), InvalidActionError, "discrete"),
    ("disc-1e400", lambda k: (HUGE, 5.0), InvalidActionError, "discrete"),
    ("disc-uint64-2**63", lambda k: (np.uint64(2**63), 5.0), InvalidActionError, "discrete"),
    ("disc-int8-minus", lambda k: (np.int8(-3), 5.0), InvalidActionError, "discrete"),
    # continuous part: values
    ("cont-nan", lambda k: (0, NAN), InvalidActionError, "continuous"),
    ("cont-inf", lambda k: (0, INF), InvalidActionError, "continuous"),
    ("cont-np.float32-nan", lambda k: (0, np.float32("nan")), InvalidActionError, "continuous"),
    ("cont-np.float16-inf", lambda k: (0, np.float16("inf")), InvalidActionError, "continuous"),
    ("cont-nan-list", lambda k: (0, [NAN]), InvalidActionError, "continuous"),
    ("cont-inf-0d-array", lambda k: (0, np.array(-INF)), InvalidActionError, "continuous"),
    ("cont-minus-1e400", lambda k: (0, -HUGE), InvalidActionError, "continuous"),
    ("cont-1e5000", lambda k: (0, 10**5000), InvalidActionError, "continuous"),
    # continuous part: types
    ("cont-True", lambda k: (0, True), InvalidActionTypeError, "continuous"),
    ("cont-np.bool_", lambda k: (0, np.bool_(False)), InvalidActionTypeError, "continuous"),
    ("cont-str-number", lambda k: (0, "5.0"), InvalidActionTypeError, "continuous"),
    ("cont-complex", lambda k: (0, 5j), InvalidActionTypeError, "continuous"),
    ("cont-Decimal", lambda k: (0, decimal.Decimal("5")), InvalidActionTypeError, "continuous"),
    ("cont-Fraction", lambda k: (0, fractions.Fraction(5)), InvalidActionTypeError, "continuous"),
    ("cont-dict", lambda k: (0, {"tau": 5.0}), InvalidActionTypeError, "continuous"),
    ("cont-set", lambda k: (0, {5.0}), InvalidActionTypeError, "continuous"),
    ("cont-object-array", lambda k: (0, np.array([5.0], dtype=object)), InvalidActionTypeError, "continuous"),
    ("cont-bool-array", lambda k: (0, np.array([True])), InvalidActionTypeError, "continuous"),
    ("cont-complex-array", lambda k: (0, np.array([5j])), InvalidActionTypeError, "continuous"),
    ("cont-list-of-str", lambda k: (0, ["5"]), InvalidActionTypeError, "continuous"),
    ("cont-1e400-in-list", lambda k: (0, [HUGE]), InvalidActionTypeError, "continuous"),
    # continuous part: shapes
    ("cont-nested-list", lambda k: (0, [[5.0]]), InvalidActionError, "continuous"),
    ("cont-array-2", lambda k: (0, np.array([5.0, 6.0])), InvalidActionError, "continuous"),
    ("cont-empty-list", lambda k: (0, []), InvalidActionError, "continuous"),
    ("cont-tuple-2", lambda k: (0, (5.0, 6.0)), InvalidActionError, "continuous"),
    # the whole action
    ("whole-3-list", lambda k: [0, 5.0, 0], InvalidActionError, "whole"),
    ("whole-1-tuple", lambda k: (0,), InvalidActionError, "whole"),
    ("whole-empty-tuple", lambda k: (), InvalidActionError, "whole"),
    ("whole-int", lambda k: 1, InvalidActionTypeError, "whole"),
    ("whole-float", lambda k: 1.0, InvalidActionTypeError, "whole"),
    ("whole-str", lambda k: "1,5", InvalidActionTypeError, "whole"),
    ("whole-bytes", lambda k: b"\x01\x05", InvalidActionTypeError, "whole"),
    ("whole-dict", lambda k: {"discrete": 1, "continuous": 5.0}, InvalidActionTypeError, "whole"),
    ("whole-set", lambda k: {0, 5.0}, InvalidActionTypeError, "whole"),
    ("whole-ndarray-3", lambda k: np.array([0, 5, 1]), InvalidActionTypeError, "whole"),
    ("whole-ndarray-2x1", lambda k: np.array([[0], [5]]), InvalidActionTypeError, "whole"),
    ("whole-ndarray-float", lambda k: np.array([0.0, 5.0]), InvalidActionTypeError, "discrete"),
    ("whole-ndarray-str", lambda k: np.array(["0", "5"]), InvalidActionTypeError, "discrete"),
    ("whole-generator", lambda k: (x for x in (0, 5.0)), InvalidActionTypeError, "whole"),
]


@pytest.mark.parametrize("agent", [DRONE, CHARGER])
@pytest.mark.parametrize(
    ("build", "cls", "part"), [c[1:] for c in AGENT_ACTION_CASES], ids=[c[0] for c in AGENT_ACTION_CASES]
)
def test_parallel_env_refuses_a_malformed_agent_action(agent, build, cls, part):
    env = parallel()
    env.step({DRONE: OK_DRONE, CHARGER: OK_CHARGER})  # mid-episode, not only at the start
    before, obs_before = snapshot(env.sim), env.state()
    actions = {DRONE: OK_DRONE, CHARGER: OK_CHARGER}
    actions[agent] = build(2 if agent == DRONE else M)
    prefix = {"discrete": "discrete action of ", "continuous": "continuous action of ", "whole": "action of "}
    text = refuses(lambda: env.step(actions), cls, agent)
    assert text.startswith(prefix[part] + agent), text
    assert snapshot(env.sim) == before and np.array_equal(env.state(), obs_before)  # nothing changed
    assert env.agents == [DRONE, CHARGER]
    env.step({DRONE: OK_DRONE, CHARGER: OK_CHARGER})  # and the env goes on


# (id, drone action, charger action, the canonical actions they must act as)
VALID_VARIANTS: list[tuple[str, Any, Any, Any, Any]] = [
    ("list-form", [1, 6.0], [2, 0.0], (1, 6.0), (2, 0.0)),
    (
        "np-int64-and-float32",
        (np.int64(1), np.float32(6.0)),
        (np.int32(2), np.float64(0)),
        (1, 6.0),
        (2, 0.0),
    ),
    ("np-uint8-disc", (np.uint8(1), 6.0), (np.uint16(3), 0.0), (1, 6.0), (3, 0.0)),
    ("shape-1-arrays", (1, np.array([6.0], np.float32)), (2, np.array([0.0])), (1, 6.0), (2, 0.0)),
    ("0d-arrays", (np.array(1), np.array(6.0)), (np.array(2), np.array(0.0)), (1, 6.0), (2, 0.0)),
    ("disc-shape-1-int-array", (np.array([1]), 6.0), (np.array([2], np.int8), 0.0), (1, 6.0), (2, 0.0)),
    ("int-continuous", (1, 6), (2, 0), (1, 6.0), (2, 0.0)),
    ("int-array-continuous", (1, np.array([6])), (2, np.array([0], np.uint8)), (1, 6.0), (2, 0.0)),
    ("whole-int-ndarray-2", np.array([1, 6]), np.array([2, 0]), (1, 6.0), (2, 0.0)),
    ("list-continuous", (1, [6.0]), (2, (0.0,)), (1, 6.0), (2, 0.0)),
    ("np-float16-continuous", (1, np.float16(6.0)), (2, np.float16(0.0)), (1, 6.0), (2, 0.0)),
    ("negative-tau-clipped", (1, -5.0), (0, -1e9), (1, 4.0), (0, 0.0)),
    ("tau-above-max-clipped", (1, 1e308), (0, 1e308), (1, 8.0), (0, 10.0)),
    ("tau-huge-int-inside-float-range", (1, 10**300), (0, 2**1000), (1, 8.0), (0, 10.0)),
    ("tau-zero", (1, 0), (0, 0), (1, 4.0), (0, 0.0)),
    ("tau-subnormal", (1, 5e-324), (0, -5e-324), (1, 4.0), (0, 0.0)),
    ("charge-huge-time-clipped", (0, 0.0), (1, 1e300), (0, 0.0), (1, 10.0)),
    ("charge-negative-time-clipped", (0, 0.0), (1, -1e300), (0, 0.0), (1, 0.0)),
    ("namedtuple", Hybrid(1, 6.0), Hybrid(2, 0.0), (1, 6.0), (2, 0.0)),
]


@pytest.mark.parametrize(
    ("drone", "charger", "canon_d", "canon_c"),
    [c[1:] for c in VALID_VARIANTS],
    ids=[c[0] for c in VALID_VARIANTS],
)
def test_parallel_env_valid_variants_act_as_their_canonical_form(drone, charger, canon_d, canon_c):
    a, b = parallel(), parallel()
    got = a.step({DRONE: drone, CHARGER: charger})
    want = b.step({DRONE: canon_d, CHARGER: canon_c})
    for x, y in zip(got[:4], want[:4], strict=True):
        for agent in (DRONE, CHARGER):
            assert np.array_equal(x[agent], y[agent])
    for agent in (DRONE, CHARGER):
        assert got[4][agent]["applied_action"] == want[4][agent]["applied_action"]
        assert type(got[4][agent]["applied_action"][0]) is int
        assert type(got[4][agent]["applied_action"][1]) is float
    assert snapshot(a.sim) == snapshot(b.sim)


def test_clipped_times_are_reported_as_applied():
    env = parallel()
    d = env.deployment
    _, _, _, _, infos = env.step({DRONE: (1, 1e308), CHARGER: (0, -3.0)})
    assert infos[DRONE]["applied_action"] == (1, float(d.tau_max[0]))
    _, _, _, _, infos = env.step({DRONE: (1, -1e308), CHARGER: (0, 0.0)})
    assert infos[DRONE]["applied_action"] == (1, float(d.tau_min[1]))
    e_k = env.sim.energy - env.sim.gamma_f * env.sim.t_drone[env.sim.pos][0]
    _, _, _, _, infos = env.step({DRONE: (0, 0.0), CHARGER: (0, 1e300)})
    assert infos[CHARGER]["applied_action"] == (
        0,
        pytest.approx((d.params.capacity - e_k) / d.params.gamma_c),
    )
    assert env.sim.energy == pytest.approx(d.params.capacity)


# ================================================================ ParallelEnv: the actions dict
DICT_CASES: list[tuple[str, Any, type[Exception], str]] = [
    ("None", None, InvalidActionError, "actions (None)"),
    ("list-of-pairs", [OK_DRONE, OK_CHARGER], InvalidActionError, "must be a dict"),
    ("tuple-of-pairs", (OK_DRONE, OK_CHARGER), InvalidActionError, "must be a dict"),
    ("str", "drone_0", InvalidActionError, "must be a dict"),
    ("items-list", [(DRONE, OK_DRONE), (CHARGER, OK_CHARGER)], InvalidActionError, "must be a dict"),
    ("empty-dict", {}, InvalidActionError, "missing 'drone_0'"),
    ("missing-drone", {CHARGER: OK_CHARGER}, InvalidActionError, "missing 'drone_0'"),
    (
        "upper-case-keys",
        {"DRONE_0": OK_DRONE, "CHARGER_0": OK_CHARGER},
        InvalidActionError,
        "missing 'drone_0'",
    ),
    ("extra-int-key", {DRONE: OK_DRONE, CHARGER: OK_CHARGER, 0: OK_DRONE}, InvalidActionError, "key 0"),
    ("extra-None-key", {DRONE: OK_DRONE, CHARGER: OK_CHARGER, None: 1}, InvalidActionError, "key None"),
    (
        "extra-spaced-key",
        {DRONE: OK_DRONE, CHARGER: OK_CHARGER, "drone_0 ": 1},
        InvalidActionError,
        "'drone_0 '",
    ),
    (
        "extra-tuple-key",
        {DRONE: OK_DRONE, CHARGER: OK_CHARGER, (DRONE,): 1},
        InvalidActionError,
        "('drone_0',)",
    ),
    (
        "extra-charger_1",
        {DRONE: OK_DRONE, CHARGER: OK_CHARGER, "charger_1": OK_CHARGER},
        InvalidActionError,
        "'charger_1'",
    ),
]


@pytest.mark.parametrize(
    ("actions", "cls", "field"), [c[1:] for c in DICT_CASES], ids=[c[0] for c in DICT_CASES]
)
def test_parallel_env_refuses_a_malformed_actions_dict(actions, cls, field):
    env = parallel()
    before = snapshot(env.sim)
    refuses(lambda: env.step(actions), cls, field, "actions")
    assert snapshot(env.sim) == before


def test_a_dict_subclass_is_accepted():
    from collections import OrderedDict

    a, b = parallel(), parallel()
    got = a.step(OrderedDict([(CHARGER, OK_CHARGER), (DRONE, OK_DRONE)]))
    want = b.step({DRONE: OK_DRONE, CHARGER: OK_CHARGER})
    assert np.array_equal(got[0][DRONE], want[0][DRONE]) and got[1] == want[1]


# ================================================================ stepping a finished episode
def _finish(env: Any, action: Any) -> None:
    for _ in range(200):
        _, _, term, trunc, _ = env.step(action)
        if (term[DRONE] or trunc[DRONE]) if isinstance(term, dict) else (term or trunc):
            return
    raise AssertionError("episode did not end")


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(lambda: (parallel(), {DRONE: (1, 8.0), CHARGER: (0, 0.0)}), id="parallel"),
        pytest.param(lambda: (_made(dcm.JOINT_ID), (M, 8.0)), id="Joint-v1"),
        pytest.param(lambda: (_made(dcm.JOINT_DISCRETE_ID), 3 * M + 2), id="JointDiscrete-v1"),
        pytest.param(lambda: (_made(dcm.JOINT_BOX_ID), np.array([1.0, 1.0])), id="JointBox-v1"),
    ],
)
def test_stepping_a_finished_episode_raises_and_reset_recovers(make):
    env, action = make()
    _finish(env, action)
    with pytest.raises(RuntimeError, match=r"reset\(\)") as e:
        env.step(action)
    one_line(e.value)
    env.reset(seed=1)
    env.step(action)


def test_refused_action_after_the_end_does_not_revive_the_episode():
    env = parallel()
    _finish(env, {DRONE: (1, 8.0), CHARGER: (0, 0.0)})
    before = snapshot(env.sim)
    with pytest.raises(RuntimeError):
        env.step({DRONE: (NAN, NAN)})
    assert snapshot(env.sim) == before and env.agents == []


# ================================================================ masked (forbidden) choices
def masked_state() -> DroneChargerParallelEnv:
    """SA1/test/001 after two observations of 8: observing is forbidden, and so are some charging
    points (found by play, asserted here)."""
    env = DroneChargerParallelEnv(deployment="SA1/test/001")
    _, infos = env.reset(seed=0)
    for _ in range(2):
        _, _, _, _, infos = env.step({DRONE: (1, 8.0), CHARGER: (0, 0.0)})
    assert infos[DRONE]["action_mask"].tolist() == [1, 0]
    assert infos[CHARGER]["action_mask"].min() == 0
    return env


def test_masked_observe_is_executed_and_fails_by_depletion():
    env = masked_state()
    energy, clock = env.sim.energy, env.sim.t_d
    _, rewards, terms, _, infos = env.step({DRONE: (1, 4.0), CHARGER: (0, 0.0)})
    assert terms[DRONE] and infos[DRONE]["case"] == "fail"
    assert infos[DRONE]["metrics"]["failure"] == "depletion" and infos[DRONE]["metrics"]["objective"] == 0.0
    assert (env.sim.energy, env.sim.t_d) == (energy, clock)  # the move was not executed
    assert rewards[DRONE] < 0


def test_masked_charging_point_is_executed_and_fails_by_depletion():
    env = masked_state()
    mask = env.sim.reachable_cps()
    ck = int(np.flatnonzero(~mask)[0])
    _, _, terms, _, infos = env.step({DRONE: (0, 0.0), CHARGER: (ck, 5.0)})
    assert terms[CHARGER] and infos[CHARGER]["metrics"]["failure"] == "depletion"


def test_unmasked_charging_point_from_the_masked_state_is_fine():
    env = masked_state()
    ck = int(np.flatnonzero(env.sim.reachable_cps())[0])
    _, _, terms, _, infos = env.step({DRONE: (0, 0.0), CHARGER: (ck, 10.0)})
    assert not terms[DRONE] and infos[DRONE]["case"] == "chg"


def test_masked_joint_action_fails_the_same_in_the_joint_view_and_the_vector_env():
    trace = [(M + 0, 8.0), (M + 0, 8.0)]
    joint = JointEnv(deployment="SA1/test/001")
    joint.reset(seed=0)
    vec = JointVectorEnv(num_envs=1, deployment="SA1/test/001")
    vec.reset(seed=0)
    for a in trace:
        joint.step(a)
        vec.step((np.array([a[0]]), np.array([a[1]])))
    assert joint.action_masks()[M:].max() == 0 and vec.action_masks()[0, M:].max() == 0
    _, r, term, _, info = joint.step((M + 1, 4.0))  # observe: masked
    _, rv, tv, _, iv = vec.step((np.array([M + 1]), np.array([4.0])))
    assert term and tv[0] and info["metrics"]["failure"] == iv["metrics"]["failure"][0] == "depletion"
    assert r == rv[0]


# ================================================================ reset: seeds and options
def _made(env_id: str, **kw: Any) -> gym.Env:
    env = gym.make(env_id, deployment=DEP, **kw)
    env.reset(seed=0)
    return env


GYM_IDS = [dcm.JOINT_ID, dcm.JOINT_DISCRETE_ID, dcm.JOINT_BOX_ID]


@pytest.mark.parametrize("env_id", GYM_IDS)
@pytest.mark.parametrize("seed", [np.int64(7), np.uint32(7), np.int8(7)], ids=["int64", "uint32", "int8"])
def test_gym_ids_take_numpy_integer_seeds(env_id, seed):
    a, b = gym.make(env_id, scenario="SA1"), gym.make(env_id, scenario="SA1")
    oa, _ = a.reset(seed=seed)
    ob, _ = b.reset(seed=7)
    assert a.unwrapped.parallel.deployment.id == b.unwrapped.parallel.deployment.id
    assert np.array_equal(oa, ob)


@pytest.mark.parametrize("env_id", GYM_IDS)
@pytest.mark.parametrize(
    "seed",
    [True, np.bool_(False), -1, 2**32, np.float64(3), "3", [3]],
    ids=lambda s: f"{type(s).__name__}-{s!r}",
)
def test_gym_ids_refuse_bad_seeds(env_id, seed):
    env = _made(env_id)
    refuses(lambda: env.reset(seed=seed), ConfigError, "seed")


@pytest.mark.parametrize("env_id", GYM_IDS)
@pytest.mark.parametrize("options", ["deployment", [("deployment", DEP)], 0], ids=["str", "pairs", "int"])
def test_gym_ids_refuse_non_dict_options(env_id, options):
    env = _made(env_id)
    refuses(lambda: env.reset(options=options), ConfigError, "options")


OPTION_DEPLOYMENT_CASES = [
    ("int", 3, ConfigError, "options['deployment']"),
    ("list", [DEP], ConfigError, "options['deployment']"),
    ("dict", {"id": DEP}, ConfigError, "options['deployment']"),
    ("other-n-m", "SA2/test/000", ConfigError, "n=10, m=4"),
    ("unknown-id", "SA1/test/999", UnknownNameError, "SA1/test/999"),
    ("bytes-id", b"SA1/test/000", ConfigError, "options['deployment']"),
]


@pytest.mark.parametrize(
    ("chosen", "cls", "field"),
    [c[1:] for c in OPTION_DEPLOYMENT_CASES],
    ids=[c[0] for c in OPTION_DEPLOYMENT_CASES],
)
def test_reset_refuses_a_bad_options_deployment(chosen, cls, field):
    env = parallel()
    refuses(lambda: env.reset(options={"deployment": chosen}), cls, field)


def test_reset_options_deployment_may_be_any_feasible_one_of_the_same_size():
    env = parallel()
    env.reset(options={"deployment": "SR1/train/042"})
    assert env.deployment.id == "SR1/train/042"
    env.reset(options={"deployment": None})  # None: the env's own draw
    assert env.deployment.id == DEP


# ================================================================ construction
CONSTRUCTION_CASES: list[tuple[str, dict[str, Any], type[Exception], str | tuple[str, ...]]] = [
    ("no-source", {}, ConfigError, "give exactly one"),
    ("two-sources", {"deployment": DEP, "scenario": "SA1"}, ConfigError, "give exactly one"),
    ("scenario-list", {"scenario": ["SA1"]}, ConfigError, "scenario (['SA1'])"),
    ("scenario-int", {"scenario": 1}, ConfigError, "scenario (1)"),
    ("scenario-unknown", {"scenario": "SA9"}, UnknownNameError, "scenario ('SA9')"),
    ("scenario-lower-case", {"scenario": "sa1"}, UnknownNameError, "scenario ('sa1')"),
    ("split-list", {"scenario": "SA1", "split": ["train"]}, ConfigError, "split (['train'])"),
    ("split-unknown", {"scenario": "SA1", "split": "val"}, UnknownNameError, "split ('val')"),
    ("split-None", {"scenario": "SA1", "split": None}, ConfigError, "split (None)"),
    ("deployment-int", {"deployment": 3}, ConfigError, "deployment (3)"),
    ("deployment-dict", {"deployment": {"id": DEP}}, ConfigError, "deployment ({'id'"),
    ("deployment-unknown-id", {"deployment": "SA1/test/050"}, UnknownNameError, "SA1/test/050"),
    ("deployments-str", {"deployments": DEP}, ConfigError, "deployments="),
    ("deployments-int", {"deployments": 3}, ConfigError, "deployments= (3)"),
    ("deployments-empty", {"deployments": []}, ConfigError, "deployments= ([])"),
    ("deployments-one-Deployment", {"deployments": get_deployment(DEP)}, ConfigError, "deployments="),
    ("deployments-ids", {"deployments": [DEP]}, ConfigError, "deployments="),
    (
        "deployments-mixed-sizes",
        {"deployments": [get_deployment(DEP), get_deployment("SA2/test/000")]},
        ConfigError,
        "share one (n, m)",
    ),
    ("reward-unknown", {"deployment": DEP, "reward": "dense"}, ConfigError, ("reward", "('dense')")),
    ("reward-None", {"deployment": DEP, "reward": None}, ConfigError, ("reward", "(None)")),
    (
        "reward_config-str",
        {"deployment": DEP, "reward_config": "paper"},
        ConfigError,
        "reward_config ('paper')",
    ),
    (
        "reward_config-dict",
        {"deployment": DEP, "reward_config": {"kind": "paper"}},
        ConfigError,
        "reward_config",
    ),
    ("render_mode-unknown", {"deployment": DEP, "render_mode": "rgb"}, ConfigError, "render_mode ('rgb')"),
    ("render_mode-list", {"deployment": DEP, "render_mode": ["ansi"]}, ConfigError, "render_mode (['ansi'])"),
]


@pytest.mark.parametrize(
    "build",
    [pytest.param(DroneChargerParallelEnv, id="parallel"), pytest.param(JointEnv, id="joint")],
)
@pytest.mark.parametrize(
    ("kwargs", "cls", "field"), [c[1:] for c in CONSTRUCTION_CASES], ids=[c[0] for c in CONSTRUCTION_CASES]
)
def test_construction_refuses_bad_arguments(build, kwargs, cls, field):
    refuses(lambda: build(**kwargs), cls, *(field if isinstance(field, tuple) else (field,)))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"deployments": tuple(load_deployments("SA1", "test")[:3])},
        {"deployments": (d for d in load_deployments("SA1", "test")[:3])},
        {"deployment": get_deployment(DEP), "reward_config": RewardConfig(kind="sparse")},
        {"scenario": "SR4", "split": "test", "reward": "sparse"},
    ],
    ids=["deployments-tuple", "deployments-generator", "reward_config", "scenario-split-reward"],
)
def test_construction_valid_variants(kwargs):
    env = DroneChargerParallelEnv(**kwargs)
    env.reset(seed=np.int64(0))
    env.step({DRONE: OK_DRONE, CHARGER: OK_CHARGER})


@pytest.mark.parametrize(
    "build",
    [
        pytest.param(lambda d: JointEnv(deployment=d), id="joint"),
        pytest.param(lambda d: gym.make(dcm.JOINT_BOX_ID, deployments=[d]), id="JointBox-v1"),
        pytest.param(lambda d: JointVectorEnv(num_envs=2, deployment=d), id="JointVectorEnv"),
        pytest.param(
            lambda d: JointDiscreteVectorEnv(num_envs=2, deployments=[d]), id="JointDiscreteVectorEnv"
        ),
        pytest.param(lambda d: ParallelVectorEnv(num_envs=2, deployment=d), id="ParallelVectorEnv"),
        pytest.param(lambda d: SB3JointVecEnv(2, deployments=[d]), id="SB3JointVecEnv"),
    ],
)
def test_every_view_refuses_an_infeasible_deployment(build):
    refuses(lambda: build(infeasible()), DeploymentError, "infeasible", "custom/infeasible")


# ================================================================ the Gymnasium ids: actions
JOINT_ACTION_CASES: list[tuple[str, Any, type[Exception], str]] = [
    ("disc-2m", (2 * M, 5.0), InvalidActionError, "discrete action of joint (8)"),
    ("disc-minus-1", (-1, 5.0), InvalidActionError, "discrete action of joint (-1)"),
    ("disc-True", (True, 5.0), InvalidActionTypeError, "discrete action of joint"),
    ("disc-float", (4.0, 5.0), InvalidActionTypeError, "discrete action of joint"),
    ("cont-nan", (4, NAN), InvalidActionError, "continuous action of joint"),
    ("cont-1e400", (4, HUGE), InvalidActionError, "continuous action of joint"),
    ("cont-str", (4, "5"), InvalidActionTypeError, "continuous action of joint"),
    ("whole-int", 4, InvalidActionTypeError, "action of joint"),
    ("whole-None", None, InvalidActionTypeError, "action of joint"),
    ("whole-float-ndarray", np.array([4.0, 5.0]), InvalidActionTypeError, "discrete action of joint"),
    ("whole-agent-dict", {DRONE: OK_DRONE, CHARGER: OK_CHARGER}, InvalidActionTypeError, "action of joint"),
    ("whole-3-tuple", (4, 5.0, 0), InvalidActionError, "action of joint"),
]
DISCRETE_ACTION_CASES: list[tuple[str, Any, str]] = [
    ("6m", 6 * M, "action (24)"),
    ("minus-1", -1, "action (-1)"),
    ("True", True, "action (True)"),
    ("np.bool_", np.bool_(True), "action"),
    ("float", 3.0, "action (3.0)"),
    ("float-array", np.array([3.0]), "action"),
    ("str", "3", "action ('3')"),
    ("None", None, "action (None)"),
    ("list", [3], "action ([3])"),
    ("array-2", np.array([3, 4]), "action (array([3, 4]))"),
    ("1e400", HUGE, "action (1000"),
    ("1e5000", 10**5000, "action (<int>)"),
    ("tuple", (3, 6.0), "action ((3, 6.0))"),
]
BOX_ACTION_CASES: list[tuple[str, Any, type[Exception], str]] = [
    ("nan", [NAN, 0.0], InvalidActionError, "must be finite"),
    ("inf", np.array([0.0, -INF], np.float32), InvalidActionError, "must be finite"),
    ("1e400", [HUGE, 0], InvalidActionError, "beyond the float range"),
    ("shape-3", [0.0, 0.0, 0.0], InvalidActionError, "shape (2,)"),
    ("shape-1", [0.0], InvalidActionError, "shape (2,)"),
    ("scalar", 0.0, InvalidActionError, "shape (2,)"),
    ("shape-2x1", [[0.0], [0.0]], InvalidActionError, "shape (2,)"),
    ("str", ["a", "b"], InvalidActionTypeError, "real numbers"),
    ("None", None, InvalidActionTypeError, "real numbers"),
    ("bools", [True, False], InvalidActionTypeError, "real numbers"),
    ("complex", [1j, 0.0], InvalidActionTypeError, "real numbers"),
    ("dict", {"u": 0.0}, InvalidActionTypeError, "real numbers"),
    ("mixed-objects", [0.5, "x"], InvalidActionTypeError, "real numbers"),
]


def _joint_refuses(env: gym.Env, action: Any, cls: type[Exception], field: str) -> None:
    base = env.unwrapped.parallel
    before, obs = snapshot(base.sim), base.state()
    refuses(lambda: env.step(action), cls, field)
    assert snapshot(base.sim) == before and np.array_equal(base.state(), obs)


@pytest.mark.parametrize(
    ("action", "cls", "field"), [c[1:] for c in JOINT_ACTION_CASES], ids=[c[0] for c in JOINT_ACTION_CASES]
)
def test_joint_id_refuses_bad_actions(action, cls, field):
    _joint_refuses(_made(dcm.JOINT_ID), action, cls, field)


@pytest.mark.parametrize(
    ("action", "field"), [c[1:] for c in DISCRETE_ACTION_CASES], ids=[c[0] for c in DISCRETE_ACTION_CASES]
)
def test_joint_discrete_id_refuses_bad_actions(action, field):
    _joint_refuses(_made(dcm.JOINT_DISCRETE_ID), action, InvalidActionError, field)


@pytest.mark.parametrize(
    ("action", "cls", "field"), [c[1:] for c in BOX_ACTION_CASES], ids=[c[0] for c in BOX_ACTION_CASES]
)
def test_joint_box_id_refuses_bad_actions(action, cls, field):
    _joint_refuses(_made(dcm.JOINT_BOX_ID), action, cls, field)


@pytest.mark.parametrize(
    ("env_id", "action", "canonical"),
    [
        (dcm.JOINT_ID, [M + 1, 6.0], (M + 1, 6.0)),
        (dcm.JOINT_ID, np.array([M + 1, 6]), (M + 1, 6.0)),
        (dcm.JOINT_ID, (np.int64(M + 1), np.array([6.0], np.float32)), (M + 1, 6.0)),
        (dcm.JOINT_DISCRETE_ID, np.int64(3 * M + 1), 3 * M + 1),
        (dcm.JOINT_DISCRETE_ID, np.array(3 * M + 1), 3 * M + 1),
        (dcm.JOINT_DISCRETE_ID, np.array([3 * M + 1], np.uint8), 3 * M + 1),
        (dcm.JOINT_BOX_ID, [0.5, -0.25], np.array([0.5, -0.25], np.float32)),
        (dcm.JOINT_BOX_ID, (np.float16(0.5), -0.25), np.array([0.5, -0.25], np.float32)),
        (dcm.JOINT_BOX_ID, np.array([1e30, -1e30]), np.array([1.0, -1.0], np.float32)),  # clipped
        (dcm.JOINT_BOX_ID, [1, 0], np.array([1.0, 0.0], np.float32)),  # ints
    ],
    ids=[
        "joint-list",
        "joint-int-ndarray",
        "joint-numpy-parts",
        "discrete-np.int64",
        "discrete-0d-array",
        "discrete-uint8-array",
        "box-list",
        "box-tuple-float16",
        "box-huge-clipped",
        "box-ints",
    ],
)
def test_gym_ids_valid_variants_act_as_their_canonical_form(env_id, action, canonical):
    a, b = _made(env_id), _made(env_id)
    got, want = a.step(action), b.step(canonical)
    assert np.array_equal(got[0], want[0]) and got[1:4] == want[1:4]
    assert got[4]["applied_action"] == want[4]["applied_action"]


TIMES_CASES = [
    ("empty", (), "times must be non-empty"),
    ("str", "468", "times ('468')"),
    ("int", 4, "times (4)"),
    ("dict", {4.0: 1}, "times ({4.0: 1})"),
    ("nan", (4.0, NAN), "times[1] (nan)"),
    ("inf", (INF,), "times[0] (inf)"),
    ("negative", (4.0, -6.0), "times[1] (-6.0)"),
    ("bool", (True, 6.0), "times[0] (True)"),
    ("str-items", ("4", "6"), "times[0] ('4')"),
    ("1e400", (HUGE,), "times[0] (1000"),
    ("None-item", (4.0, None), "times[1] (None)"),
]


@pytest.mark.parametrize(
    "build",
    [
        pytest.param(
            lambda t: gym.make(dcm.JOINT_DISCRETE_ID, deployment=DEP, times=t), id="JointDiscrete-v1"
        ),
        pytest.param(
            lambda t: DiscreteJointActions(JointEnv(deployment=DEP), times=t), id="DiscreteJointActions"
        ),
        pytest.param(lambda t: JointDiscreteVectorEnv(num_envs=2, deployment=DEP, times=t), id="vector"),
        pytest.param(lambda t: SB3JointVecEnv(2, times=t, deployment=DEP), id="SB3JointVecEnv"),
    ],
)
@pytest.mark.parametrize(("times", "field"), [c[1:] for c in TIMES_CASES], ids=[c[0] for c in TIMES_CASES])
def test_discrete_adapters_refuse_bad_times(build, times, field):
    refuses(lambda: build(times), ConfigError, field)


@pytest.mark.parametrize("times", [[5, 7], np.array([5.0, 7.0]), (0, 10.0), (np.float32(5), np.int64(7))])
def test_discrete_adapters_take_valid_times(times):
    env = gym.make(dcm.JOINT_DISCRETE_ID, deployment=DEP, times=times)
    env.reset(seed=0)
    assert env.action_space.n == 2 * M * len(times)
    assert env.unwrapped.m == M and env.get_wrapper_attr("times") == tuple(float(t) for t in times)


# ================================================================ vector envs
NUM_ENVS_CASES = [0, -1, True, 2.0, "2", None, HUGE, MAX_NUM_ENVS + 1, np.float64(2)]


@pytest.mark.parametrize(
    "build",
    [
        pytest.param(JointVectorEnv, id="JointVectorEnv"),
        pytest.param(ParallelVectorEnv, id="ParallelVectorEnv"),
        pytest.param(JointBoxVectorEnv, id="JointBoxVectorEnv"),
    ],
)
@pytest.mark.parametrize("num_envs", NUM_ENVS_CASES, ids=lambda v: f"{type(v).__name__}-{str(v)[:12]}")
def test_vector_envs_refuse_bad_num_envs(build, num_envs):
    refuses(lambda: build(num_envs=num_envs, deployment=DEP), ConfigError, "num_envs")


def vec(cls: type = JointVectorEnv, b: int = 2, **kw: Any) -> Any:
    env = cls(num_envs=b, scenario="SA1", split="test", **kw)
    env.reset(seed=0)
    return env


VECTOR_SEED_CASES: list[tuple[str, Any, str]] = [
    ("minus-1", -1, "seed (-1)"),
    ("True", True, "seed (True)"),
    ("2**32", 2**32, "seed (4294967296)"),
    ("last-env-beyond-2**32", 2**32 - 1, "seed + 1 (4294967296)"),
    ("2**70", 2**70, "seed (1180591620717411303424)"),
    ("float", 3.0, "seed (3.0)"),
    ("str", "3", "seed ('3')"),
    ("ndarray", np.array([1, 2]), "seed (array([1, 2]))"),
    ("list-short", [1], "seed list length (1)"),
    ("list-bool", [True, 1], "seed[0] (True)"),
    ("list-negative", [1, -1], "seed[1] (-1)"),
    ("list-str", ["a", 1], "seed[0] ('a')"),
    ("list-float", [1.0, 2], "seed[0] (1.0)"),
    ("list-2**32", [0, 2**32], "seed[1] (4294967296)"),
]


@pytest.mark.parametrize(
    ("seed", "field"), [c[1:] for c in VECTOR_SEED_CASES], ids=[c[0] for c in VECTOR_SEED_CASES]
)
def test_vector_env_refuses_bad_seeds(seed, field):
    env = vec()
    refuses(lambda: env.reset(seed=seed), ConfigError, field)


@pytest.mark.parametrize(
    "seed",
    [np.int64(5), [np.int64(5), np.uint32(6)], (5, 6), [5, None]],
    ids=["np.int64", "list-of-numpy", "tuple", "list-with-None"],
)
def test_vector_env_takes_numpy_and_list_seeds(seed):
    env = vec()
    obs, _ = env.reset(seed=seed)
    first = DroneChargerParallelEnv(scenario="SA1", split="test")
    o0, _ = first.reset(seed=5)
    assert np.array_equal(obs[0], o0[DRONE])


@pytest.mark.parametrize(
    ("options", "field"),
    [
        ("x", "options ('x')"),
        ([("reset_mask", None)], "options ([('reset_mask', None)])"),
        (3, "options (3)"),
        ({"reset_mask": [True, False]}, "options['reset_mask']"),
        ({"reset_mask": np.array([1, 0])}, "options['reset_mask']"),
        ({"reset_mask": np.ones(3, bool)}, "options['reset_mask']"),
        ({"deployment": 3}, "options['deployment'] (3)"),
        ({"deployment": "SA1/train/000"}, "options['deployment'] ('SA1/train/000')"),
        ({"deployment": infeasible()}, "options['deployment']"),
    ],
    ids=[
        "str",
        "pairs",
        "int",
        "mask-list",
        "mask-int",
        "mask-shape",
        "dep-int",
        "dep-not-in-env",
        "dep-infeasible",
    ],
)
def test_vector_env_refuses_bad_options(options, field):
    env = vec()
    refuses(lambda: env.reset(options=options), ConfigError, field)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"reward_config": "paper"}, "reward_config ('paper')"),
        ({"reward": "dense"}, "('dense')"),
        ({"render_mode": "ansi"}, "render_mode ('ansi')"),
        ({"scenario": ["SA1"]}, "scenario (['SA1'])"),
    ],
    ids=["reward_config-str", "reward-unknown", "render_mode", "scenario-list"],
)
def test_vector_env_refuses_bad_construction(kwargs, field):
    args = {"num_envs": 2, "scenario": "SA1", **kwargs}
    refuses(lambda: JointVectorEnv(**args), ConfigError, field)


def A(d: Any, c: Any) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(d), np.asarray(c)


VECTOR_ACTION_CASES: list[tuple[str, Any, type[Exception], str]] = [
    (
        "disc-float-dtype",
        A([4.0, 4.0], [5.0, 5.0]),
        InvalidActionTypeError,
        "joint discrete action (dtype float64)",
    ),
    (
        "disc-bool-dtype",
        A([True, False], [5.0, 5.0]),
        InvalidActionTypeError,
        "joint discrete action (dtype bool)",
    ),
    ("disc-str-dtype", A(["4", "4"], [5.0, 5.0]), InvalidActionTypeError, "joint discrete action"),
    ("disc-minus-1", A([4, -1], [5.0, 5.0]), InvalidActionError, "joint discrete action of env 1 (-1)"),
    (
        "disc-uint64-2**63",
        (np.array([2**63, 4], np.uint64), np.array([5.0, 5.0])),
        InvalidActionError,
        "joint discrete action of env 0 (9223372036854775808)",
    ),
    ("disc-1e400", ([HUGE, 4], [5.0, 5.0]), InvalidActionTypeError, "joint discrete action (dtype object)"),
    (
        "disc-shape-1x2",
        A([[4, 4]], [5.0, 5.0]),
        InvalidActionError,
        "joint discrete action must have shape (2,)",
    ),
    ("disc-scalar", A(4, [5.0, 5.0]), InvalidActionError, "joint discrete action must have shape (2,)"),
    ("cont-inf", A([4, 4], [5.0, INF]), InvalidActionError, "joint continuous action of env 1 (inf)"),
    ("cont-str", A([4, 4], ["5", "5"]), InvalidActionTypeError, "joint continuous action (dtype <U1)"),
    (
        "cont-complex",
        A([4, 4], [1j, 1j]),
        InvalidActionTypeError,
        "joint continuous action (dtype complex128)",
    ),
    ("cont-bool", A([4, 4], [True, True]), InvalidActionTypeError, "joint continuous action (dtype bool)"),
    ("cont-1e400", ([4, 4], [HUGE, 5.0]), InvalidActionTypeError, "joint continuous action (dtype object)"),
    (
        "cont-shape-2x2",
        A([4, 4], np.zeros((2, 2))),
        InvalidActionError,
        "joint continuous action must have shape",
    ),
    ("pair-None", None, InvalidActionTypeError, "actions (NoneType)"),
    ("pair-dict", {"a": 1}, InvalidActionTypeError, "actions (dict)"),
    ("pair-one-array", np.zeros((2, 2)), InvalidActionTypeError, "actions (ndarray)"),
    ("pair-3", (np.array([4, 4]), np.zeros(2), 0), InvalidActionTypeError, "actions (tuple)"),
]


@pytest.mark.parametrize(
    ("actions", "cls", "field"), [c[1:] for c in VECTOR_ACTION_CASES], ids=[c[0] for c in VECTOR_ACTION_CASES]
)
def test_joint_vector_env_refuses_bad_actions(actions, cls, field):
    env = vec()
    before = env.sim.state_dict(np.arange(2))
    refuses(lambda: env.step(actions), cls, field)
    after = env.sim.state_dict(np.arange(2))
    assert all(np.array_equal(before[k], after[k]) for k in before)


VECTOR_ADAPTER_CASES: list[tuple[str, type, Any, type[Exception], str]] = [
    ("discrete-24", JointDiscreteVectorEnv, np.array([24, 3]), InvalidActionError, "action of env 0 (24)"),
    ("discrete-float", JointDiscreteVectorEnv, np.array([3.0, 3.0]), InvalidActionTypeError, "dtype float64"),
    ("discrete-bool", JointDiscreteVectorEnv, np.array([True, True]), InvalidActionTypeError, "dtype bool"),
    ("discrete-shape-3", JointDiscreteVectorEnv, np.array([3, 3, 3]), InvalidActionError, "shape (2,)"),
    ("discrete-None", JointDiscreteVectorEnv, None, InvalidActionError, "shape (2,)"),
    ("discrete-1e400", JointDiscreteVectorEnv, [HUGE, 3], InvalidActionTypeError, "dtype object"),
    ("box-nan", JointBoxVectorEnv, np.array([[NAN, 0], [0, 0]]), InvalidActionError, "action of env 0"),
    ("box-shape-2x3", JointBoxVectorEnv, np.zeros((2, 3)), InvalidActionError, "shape (2, 2)"),
    ("box-flat", JointBoxVectorEnv, np.zeros(4), InvalidActionError, "shape (2, 2)"),
    ("box-str", JointBoxVectorEnv, np.full((2, 2), "a"), InvalidActionTypeError, "real numbers"),
    ("box-bool", JointBoxVectorEnv, np.zeros((2, 2), bool), InvalidActionTypeError, "real numbers"),
    ("box-complex", JointBoxVectorEnv, np.zeros((2, 2), complex), InvalidActionTypeError, "real numbers"),
    ("box-1e400", JointBoxVectorEnv, [[HUGE, 0], [0, 0]], InvalidActionTypeError, "real numbers"),
]


@pytest.mark.parametrize(
    ("cls_env", "actions", "cls", "field"),
    [c[1:] for c in VECTOR_ADAPTER_CASES],
    ids=[c[0] for c in VECTOR_ADAPTER_CASES],
)
def test_vector_adapters_refuse_bad_actions(cls_env, actions, cls, field):
    env = vec(cls_env)
    refuses(lambda: env.step(actions), cls, field)


OKV = {DRONE: (np.array([1, 1]), np.array([6.0, 6.0])), CHARGER: (np.array([0, 0]), np.array([0.0, 0.0]))}
PARALLEL_VECTOR_CASES: list[tuple[str, Any, type[Exception], str]] = [
    ("extra-key", {**OKV, "drone_1": OKV[DRONE]}, InvalidActionError, "actions key 'drone_1'"),
    ("extra-int-key", {**OKV, 0: OKV[DRONE]}, InvalidActionError, "actions key 0"),
    ("missing-drone", {CHARGER: OKV[CHARGER]}, InvalidActionError, "missing ['drone_0']"),
    ("list", [OKV[DRONE], OKV[CHARGER]], InvalidActionTypeError, "actions (list)"),
    (
        "drone-not-a-pair",
        {**OKV, DRONE: np.zeros((2, 2))},
        InvalidActionTypeError,
        "action of drone_0 (ndarray)",
    ),
    (
        "drone-disc-2",
        {**OKV, DRONE: (np.array([2, 1]), np.zeros(2))},
        InvalidActionError,
        "drone_0 of env 0 (2)",
    ),
    (
        "drone-nan",
        {**OKV, DRONE: (np.array([1, 1]), np.array([6.0, NAN]))},
        InvalidActionError,
        "drone_0 of env 1",
    ),
    (
        "charger-float",
        {**OKV, CHARGER: (np.zeros(2), np.zeros(2))},
        InvalidActionTypeError,
        "charger_0 (dtype",
    ),
    (
        "charger-shape",
        {**OKV, CHARGER: (np.zeros(3, int), np.zeros(3))},
        InvalidActionError,
        "charger_0 must have",
    ),
]


@pytest.mark.parametrize(
    ("actions", "cls", "field"),
    [c[1:] for c in PARALLEL_VECTOR_CASES],
    ids=[c[0] for c in PARALLEL_VECTOR_CASES],
)
def test_parallel_vector_env_refuses_bad_actions(actions, cls, field):
    env = vec(ParallelVectorEnv)
    refuses(lambda: env.step(actions), cls, field)


def test_vector_env_ignores_the_action_of_an_env_being_reset():
    """NEXT_STEP autoreset: the step after an episode ends resets that env and ignores its action,
    so a garbage discrete value there is not refused (documented); the others are still checked."""
    env = JointVectorEnv(num_envs=2, deployment="SA1/test/001")
    env.reset(seed=0)
    for _ in range(3):  # two observations, then a masked one: env 0 and env 1 fail
        _, _, term, _, _ = env.step((np.array([M, M]), np.array([8.0, 8.0])))
    assert term.all()
    env.step((np.array([99, 99]), np.array([NAN, NAN])))  # both being reset: ignored
    with pytest.raises(InvalidActionError, match="env 1"):
        env.step((np.array([M, 99]), np.array([8.0, 8.0])))


SB3_CASES: list[tuple[str, str, Any, type[Exception], str]] = [
    ("discrete-24", "discrete", np.array([24, 3]), InvalidActionError, "action of env 0 (24)"),
    ("discrete-float", "discrete", np.array([3.0, 3.0]), InvalidActionError, "dtype float64"),
    ("discrete-shape-3", "discrete", np.array([3, 3, 3]), InvalidActionError, "shape (2,)"),
    ("discrete-str", "discrete", np.array(["3", "3"]), InvalidActionError, "dtype <U1"),
    ("box-nan", "box", np.array([[NAN, 0.0], [0.0, 0.0]]), InvalidActionError, "must be finite"),
    ("box-flat", "box", np.zeros(2), InvalidActionError, "shape (B, 2)"),
    ("box-str", "box", np.full((2, 2), "a"), InvalidActionTypeError, "real numbers"),
    ("box-complex", "box", np.zeros((2, 2), complex), InvalidActionTypeError, "real numbers"),
]


@pytest.mark.parametrize(
    ("kind", "actions", "cls", "field"), [c[1:] for c in SB3_CASES], ids=[c[0] for c in SB3_CASES]
)
def test_sb3_vec_env_refuses_bad_actions(kind, actions, cls, field):
    env = SB3JointVecEnv(2, actions=kind, scenario="SA1", split="test")
    env.seed(0)
    env.reset()
    refuses(lambda: env.step(actions), cls, field)


@pytest.mark.parametrize(
    ("kwargs", "cls", "field"),
    [
        ({"actions": "multi"}, ConfigError, "actions ('multi')"),
        ({"actions": ["discrete"]}, ConfigError, "actions (['discrete'])"),
        ({"num_envs": 0}, ConfigError, "num_envs (0)"),
        ({"reward_config": "sparse"}, ConfigError, "reward_config ('sparse')"),
    ],
    ids=["actions-unknown", "actions-list", "num_envs-0", "reward_config-str"],
)
def test_sb3_vec_env_refuses_bad_construction(kwargs, cls, field):
    args = {"num_envs": 2, "scenario": "SA1", **kwargs}
    refuses(lambda: SB3JointVecEnv(**args), cls, field)


def test_sb3_vec_env_refuses_a_bad_seed_at_reset():
    env = SB3JointVecEnv(2, scenario="SA1")
    env.seed(-1)
    refuses(env.reset, ConfigError, "seed[0] (-1)")


# ================================================================ the AEC view
@pytest.mark.parametrize(
    ("drone", "charger", "cls", "field"),
    [
        ((1, NAN), OK_CHARGER, InvalidActionError, "continuous action of drone_0"),
        (OK_DRONE, (M, 0.0), InvalidActionError, "discrete action of charger_0 (4)"),
        (OK_DRONE, "x", InvalidActionTypeError, "action of charger_0"),
    ],
    ids=["drone-nan", "charger-out-of-range", "charger-str"],
)
def test_aec_view_refuses_bad_actions(drone, charger, cls, field):
    env = aec_env(deployment=DEP)
    env.reset(seed=0)
    env.step(drone)  # collected; the parallel step runs when the last agent has acted
    refuses(lambda: env.step(charger), cls, field)


# ================================================================ Deployment.from_dict
BASE = load_deployments("SA1", "test")[0].to_dict()


def _edit(path: list[Any], value: Any, delete: bool = False) -> Callable[[dict], dict]:
    def edit(d: dict) -> dict:
        target = d
        for key in path[:-1]:
            target = target[key]
        if delete:
            del target[path[-1]]
        else:
            target[path[-1]] = value
        return d

    return edit


DEPLOYMENT_CASES: list[tuple[str, Callable[[dict], Any], str]] = [
    ("not-a-dict", lambda d: [d], "must be a JSON object, got list"),
    ("None", lambda d: None, "must be a JSON object, got NoneType"),
    ("missing-id", _edit(["id"], None, delete=True), "'id' is missing"),
    ("missing-pois", _edit(["pois"], None, delete=True), "'pois' is missing"),
    (
        "missing-charging_points",
        _edit(["charging_points"], None, delete=True),
        "'charging_points' is missing",
    ),
    ("id-int", _edit(["id"], 3), "'id' (3)"),
    ("id-empty", _edit(["id"], ""), "'id' ('')"),
    ("id-newline", _edit(["id"], "a\nb"), "'id' ('a\\nb')"),
    ("id-escape", _edit(["id"], "\x1b[31mred"), "'id'"),
    ("id-1e5000", _edit(["id"], 10**5000), "'id' (<int>)"),
    ("scenario-int", _edit(["scenario"], 1), "'scenario' (1)"),
    ("type-X", _edit(["type"], "X"), "'type' ('X')"),
    ("type-list", _edit(["type"], ["A"]), "'type' (['A'])"),
    ("seed-float", _edit(["seed"], 1.5), "'seed' (1.5)"),
    ("seed-bool", _edit(["seed"], True), "'seed' (True)"),
    ("seed-negative", _edit(["seed"], -1), "'seed' (-1)"),
    ("seed-str", _edit(["seed"], "1"), "'seed' ('1')"),
    ("pois-empty", _edit(["pois"], []), "'pois' must be a non-empty list"),
    ("pois-dict", _edit(["pois"], {}), "'pois' must be a non-empty list"),
    ("poi-list", _edit(["pois", 0], [1, 2]), "'pois[0]' ([1, 2])"),
    ("poi-missing-tau_max", _edit(["pois", 3, "tau_max"], None, delete=True), "'pois[3].tau_max' is missing"),
    ("poi-x-nan", _edit(["pois", 0, "x"], NAN), "'pois[0].x' (nan)"),
    ("poi-x-inf", _edit(["pois", 0, "x"], -INF), "'pois[0].x' (-inf)"),
    ("poi-x-1e400", _edit(["pois", 0, "x"], HUGE), "'pois[0].x' (1000"),
    ("poi-y-1e5000", _edit(["pois", 1, "y"], 10**5000), "'pois[1].y' (<int>)"),
    ("poi-x-str", _edit(["pois", 0, "x"], "1"), "'pois[0].x' ('1')"),
    ("poi-x-bool", _edit(["pois", 0, "x"], True), "'pois[0].x' (True)"),
    ("poi-x-None", _edit(["pois", 0, "x"], None), "'pois[0].x' (None)"),
    ("poi-x-negative", _edit(["pois", 0, "x"], -1.0), "'pois[0].x' (-1.0) must lie in [0, 1000.0]"),
    ("poi-y-outside", _edit(["pois", 0, "y"], 1000.5), "'pois[0].y' (1000.5) must lie in"),
    ("poi-tau_min-0", _edit(["pois", 0, "tau_min"], 0.0), "'pois[0].tau_min' (0.0) must be > 0"),
    ("poi-tau_max-below-min", _edit(["pois", 2, "tau_max"], 3.0), "'pois[2].tau_max' (3.0) must be >="),
    ("poi-tau_max-1e400", _edit(["pois", 0, "tau_max"], HUGE), "'pois[0].tau_max' (1000"),
    ("pois-reversed", lambda d: {**d, "pois": d["pois"][::-1]}, "must be in visiting order"),
    ("cps-empty", _edit(["charging_points"], []), "'charging_points' must be a non-empty list"),
    ("cp-not-depot-first", _edit(["charging_points", 0, "x"], 1.0), "'charging_points[0]'"),
    ("cp-missing-y", _edit(["charging_points", 1, "y"], None, delete=True), "'charging_points[1]'"),
    ("cp-nan", _edit(["charging_points", 2, "y"], NAN), "'charging_points[2].y' (nan)"),
    ("cp-1e400", _edit(["charging_points", 1, "x"], HUGE), "'charging_points[1].x' (1000"),
    ("cp-list", _edit(["charging_points", 1], [1, 2]), "'charging_points[1]' ([1, 2])"),
    ("params-list", _edit(["params"], [1]), "params ([1]) must be a dict"),
    ("params-None", _edit(["params"], None), "params (None) must be a dict"),
    ("params-unknown-field", _edit(["params", "wind"], 3.0), "unknown fields ['wind']"),
    ("params-capacity-negative", _edit(["params", "capacity"], -60), "capacity (-60)"),
    ("params-capacity-nan", _edit(["params", "capacity"], NAN), "capacity (nan)"),
    ("params-gamma_c-tiny", _edit(["params", "gamma_c"], 1e-308), "capacity / gamma_c"),
    ("params-depot-moved", _edit(["params", "depot_x"], 400.0), "'charging_points[0]'"),
    ("params-tau_min-above-choices", _edit(["params", "tau_min"], 9.0), "tau_max_choices"),
    (
        "infeasible-tau_min",
        lambda d: [p.update(tau_min=1e300, tau_max=1e300) for p in d["pois"]] and d,
        "infeasible",
    ),
]


@pytest.mark.parametrize(
    ("edit", "field"), [c[1:] for c in DEPLOYMENT_CASES], ids=[c[0] for c in DEPLOYMENT_CASES]
)
def test_deployment_from_dict_refuses(edit, field):
    doc = edit(copy.deepcopy(BASE))
    text = refuses(lambda: Deployment.from_dict(doc, source="mine.json"), DeploymentError, field)
    assert text.startswith("mine.json"), text


@pytest.mark.parametrize(
    "edit",
    [
        _edit(["extra_note"], "kept"),
        _edit(["pois", 0, "label"], "extra keys in a PoI are ignored"),
        _edit(["seed"], None),
        _edit(["seed"], 10**30),
        _edit(["params"], None, delete=True),
        _edit(["pois", 0, "x"], int(BASE["pois"][0]["x"])),
        _edit(["id"], "Ödön/ünïcode"),
    ],
    ids=[
        "extra-key",
        "poi-extra-key",
        "seed-null",
        "seed-big",
        "params-missing",
        "int-coordinate",
        "unicode-id",
    ],
)
def test_deployment_from_dict_valid_variants(edit):
    doc = edit(copy.deepcopy(BASE))
    d = Deployment.from_dict(doc)
    env = DroneChargerParallelEnv(deployment=d)
    env.reset(seed=0)
    env.step({DRONE: OK_DRONE, CHARGER: OK_CHARGER})


def _direct(**kw: Any) -> Deployment:
    d = load_deployments("SA1", "test")[0]
    fields = {f.name: getattr(d, f.name) for f in dataclasses.fields(d)}
    fields.update(id="direct", **kw)
    return Deployment(**fields)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"poi_xy": np.full((10, 2), np.nan)}, "poi_xy"),
        ({"poi_xy": np.zeros((10, 3))}, "poi_xy has shape (10, 3)"),
        ({"poi_xy": np.zeros(10)}, "poi_xy has shape (10,)"),
        ({"poi_xy": np.zeros((0, 2)), "tau_min": [], "tau_max": []}, "poi_xy has shape (0, 2)"),
        ({"tau_min": np.full(3, 4.0)}, "tau_min has shape (3,)"),
        ({"tau_max": np.full(10, np.inf)}, "tau_max"),
        ({"tau_min": np.zeros(10)}, "0 < tau_min <= tau_max"),
        ({"cp_xy": np.zeros((0, 2))}, "cp_xy has shape (0, 2)"),
        ({"cp_xy": "abc"}, "cp_xy ('abc')"),
        ({"params": "default"}, "params ('default')"),
        ({"params": {"capacity": 60.0}}, "must be a PhysicalParams"),
    ],
    ids=[
        "poi-nan",
        "poi-3-columns",
        "poi-1d",
        "no-pois",
        "tau_min-length",
        "tau_max-inf",
        "tau_min-0",
        "no-cps",
        "cp-str",
        "params-str",
        "params-dict",
    ],
)
def test_deployment_built_in_python_is_checked(kwargs, field):
    text = refuses(lambda: _direct(**kwargs), DeploymentError, field)
    assert "'direct'" in text


# ================================================================ PhysicalParams
PARAMS_CASES: list[tuple[str, dict[str, Any], str]] = [
    ("area_size-0", {"area_size": 0}, "area_size (0)"),
    ("drone_speed-negative", {"drone_speed": -25.0}, "drone_speed (-25.0)"),
    ("charger_speed-inf", {"charger_speed": INF}, "charger_speed (inf)"),
    ("gamma_f-nan", {"gamma_f": NAN}, "gamma_f (nan)"),
    ("gamma_o-negative", {"gamma_o": -1.0}, "gamma_o (-1.0)"),
    ("gamma_c-np.bool_", {"gamma_c": np.bool_(True)}, "gamma_c (np.True_)"),
    ("tau_min-complex", {"tau_min": 4j}, "tau_min (4j)"),
    ("tau_min-Decimal", {"tau_min": decimal.Decimal(4)}, "tau_min (Decimal('4'))"),
    ("cp_radius-negative", {"cp_radius": -1.0}, "cp_radius (-1.0)"),
    ("min_dist_factor-str", {"min_dist_factor": "0.5"}, "min_dist_factor ('0.5')"),
    ("depot_y-outside", {"depot_y": 1001.0}, "depot_y (1001.0)"),
    ("depot_x-1e400", {"depot_x": HUGE}, "depot_x (1000"),
    ("tau_max_choices-empty", {"tau_max_choices": ()}, "tau_max_choices (())"),
    ("tau_max_choices-below-tau_min", {"tau_max_choices": (3.0, 8.0)}, "tau_max_choices ((3.0, 8.0))"),
    ("tau_max_choices-nan", {"tau_max_choices": (6.0, NAN)}, "tau_max_choices"),
    ("tau_max_choices-dict", {"tau_max_choices": {6.0: 1}}, "tau_max_choices ({6.0: 1})"),
    ("tau_max_choices-set", {"tau_max_choices": {6.0}}, "tau_max_choices ({6.0})"),
    ("tau_max_choices-2d-array", {"tau_max_choices": np.array([[6.0, 7.0]])}, "tau_max_choices[0]"),
    ("tau_max_choices-None-item", {"tau_max_choices": (6.0, None)}, "tau_max_choices[1] (None)"),
    ("tau_max_choices-1e400", {"tau_max_choices": (6.0, HUGE)}, "tau_max_choices ((6.0, inf))"),
    ("capacity-over-gamma_c-inf", {"capacity": 1e300, "gamma_c": 1e-300}, "capacity / gamma_c"),
]


@pytest.mark.parametrize(("kwargs", "field"), [c[1:] for c in PARAMS_CASES], ids=[c[0] for c in PARAMS_CASES])
def test_params_refuse(kwargs, field):
    refuses(lambda: PhysicalParams(**kwargs), ConfigError, field)


@pytest.mark.parametrize(
    ("value", "cls", "field"),
    [
        ("params", ConfigError, "params ('params')"),
        ({"capacity": 60.0, "speed": 1}, ConfigError, "unknown fields ['speed']"),
        ({"tau_max_choices": [6.0, "7"]}, ConfigError, "tau_max_choices[1] ('7')"),
    ],
    ids=["not-a-dict", "unknown-field", "str-choice"],
)
def test_params_from_dict_refuses(value, cls, field):
    refuses(lambda: PhysicalParams.from_dict(value), cls, field)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"capacity": np.float32(60.0)},
        {"capacity": np.int64(60)},
        {"capacity": fractions.Fraction(60)},
        {"tau_max_choices": np.array([6.0, 7.0])},
        {"tau_max_choices": [6, 7, 8]},
        {"gamma_o": 0},
    ],
    ids=["np.float32", "np.int64", "Fraction", "choices-ndarray", "choices-list-of-int", "gamma_o-0"],
)
def test_params_valid_variants(kwargs):
    p = PhysicalParams(**kwargs)
    assert all(type(t) is float for t in p.tau_max_choices)
    assert all(type(v) is float for k, v in p.to_dict().items() if k != "tau_max_choices")
    assert PhysicalParams.from_dict(json.loads(json.dumps(p.to_dict()))) == p  # numpy types became floats


# ================================================================ random hostile objects
leaf = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**500), max_value=10**500)
    | st.floats()
    | st.complex_numbers()
    | st.text(max_size=4)
    | st.binary(max_size=4)
    | st.sampled_from([np.nan, np.inf, np.int64(1), np.bool_(True), np.float32(5), np.uint64(2**63)])
)
hostile = st.recursive(
    leaf,
    lambda kids: (
        st.lists(kids, max_size=3)
        | st.tuples(kids, kids)
        | st.dictionaries(st.text(max_size=3), kids, max_size=2)
        | kids.map(lambda x: np.array([x], dtype=object))
    ),
    max_leaves=6,
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(drone=hostile, charger=hostile)
def test_random_actions_raise_only_the_packages_errors_and_change_nothing(drone, charger):
    env = parallel()
    before = snapshot(env.sim)
    try:
        env.step({DRONE: drone, CHARGER: charger})
    except (InvalidActionError, InvalidActionTypeError) as e:
        one_line(e)
        assert snapshot(env.sim) == before


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(env_id=st.sampled_from(GYM_IDS), action=hostile)
def test_random_actions_to_the_gym_ids_raise_only_the_packages_errors(env_id, action):
    env = _made(env_id)
    base = env.unwrapped.parallel
    before = snapshot(base.sim)
    try:
        env.step(action)
    except (InvalidActionError, InvalidActionTypeError) as e:
        one_line(e)
        assert snapshot(base.sim) == before


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=hostile, options=hostile)
def test_random_reset_arguments_raise_only_config_errors(seed, options):
    env = parallel()
    try:
        env.reset(seed=seed, options=options)
    except (ConfigError, UnknownNameError, DeploymentError) as e:
        one_line(e)


VECTOR_ENVS = {cls.__name__: vec(cls) for cls in (JointVectorEnv, JointDiscreteVectorEnv, JointBoxVectorEnv)}


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    name=st.sampled_from(sorted(VECTOR_ENVS)), disc=hostile, cont=hostile, seed=hostile, pair=st.booleans()
)
def test_random_vector_inputs_raise_only_the_packages_errors(name, disc, cont, seed, pair):
    env = VECTOR_ENVS[name]
    try:
        env.reset(seed=seed)
    except ConfigError as e:
        one_line(e)
        env.reset(seed=0)
    try:
        env.step((disc, cont) if pair else disc)
    except (InvalidActionError, InvalidActionTypeError) as e:
        one_line(e)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(actions=st.dictionaries(st.sampled_from([DRONE, CHARGER, "drone_1"]), hostile, max_size=3) | hostile)
def test_random_parallel_vector_actions_raise_only_the_packages_errors(actions):
    env = VECTOR_ENVS.setdefault("ParallelVectorEnv", vec(ParallelVectorEnv))
    try:
        env.step(actions)
    except (InvalidActionError, InvalidActionTypeError) as e:
        one_line(e)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    path=st.sampled_from(["id", "scenario", "type", "seed", "pois", "charging_points", "params"]),
    value=hostile | st.dictionaries(st.text(max_size=3) | st.integers(), hostile, max_size=3),
)
def test_random_deployment_fields_raise_only_deployment_errors(path, value):
    doc = copy.deepcopy(BASE)
    doc[path] = value
    try:
        Deployment.from_dict(doc)
    except DeploymentError as e:
        one_line(e)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    field=st.sampled_from([f.name for f in dataclasses.fields(PhysicalParams)]),
    value=hostile,
)
def test_random_params_raise_only_config_errors(field, value):
    try:
        PhysicalParams(**{field: value})
    except ConfigError as e:
        one_line(e)
