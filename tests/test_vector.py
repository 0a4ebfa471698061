"""The native vector env against the reference: Gymnasium's sync vector env of JointEnv and
a loop of ParallelEnvs, stage by stage, with random masked (and some unmasked) actions."""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from conftest import hand_deployment
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode

import drone_charger_marl as dcm
from baselines.grd import grd_decision
from drone_charger_marl import constants as C
from drone_charger_marl.env import CHARGER, DRONE, DroneChargerParallelEnv
from drone_charger_marl.errors import ConfigError, InvalidActionError, InvalidActionTypeError
from drone_charger_marl.simulator import Simulator
from drone_charger_marl.vector import (
    DeploymentSampler,
    JointBoxVectorEnv,
    JointDiscreteVectorEnv,
    JointVectorEnv,
    ParallelVectorEnv,
)

STYLES = 4
"""Env i acts in style i % 4: 0 masked uniform, 1 GRD (successes), 2 always charge (reaches
truncation), 3 uniform over all actions (unmasked choices: depletion)."""


def joint_actions(
    rng: np.random.Generator,
    mask: np.ndarray,
    m: int,
    styles: np.ndarray,
    sims: list[Simulator] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One joint action per env; times drawn beyond the bounds so clipping is exercised.

    Style-1 envs follow GRD on the reference sub-env's simulator (``sims``) so that some
    episodes succeed; their times are GRD's (tau_max, or a full charge).
    """
    b = mask.shape[0]
    a_dis = np.zeros(b, dtype=np.int64)
    times = rng.uniform(-2.0, 12.0, size=(b, 1))
    for e in range(b):
        if styles[e] == 1 and sims is not None:
            decision = grd_decision(sims[e])
            if decision is not None:
                a, ck, _full = decision
                a_dis[e] = m * a + ck
                times[e] = sims[e].tau_max[sims[e].done] if a == 1 and sims[e].done < sims[e].n else 12.0
                continue
        allowed = np.flatnonzero(mask[e])
        charge = allowed[allowed < m]
        style = styles[e]
        if style == 3 or allowed.size == 0:
            a_dis[e] = rng.integers(2 * m)
        elif style == 1 and mask[e, m]:
            a_dis[e] = m + rng.integers(m)
        elif style in (1, 2) and charge.size:
            a_dis[e] = rng.choice(charge)
        else:
            a_dis[e] = rng.choice(allowed)
    return a_dis, times.astype(np.float32)


def assert_infos_equal(ref: dict[str, Any], ours: dict[str, Any], path: str = "info") -> None:
    """Same keys, masks, dtypes and values; ``applied_action`` tuples against our (B, 2) rows."""
    assert set(ref) == set(ours), (path, sorted(set(ref) ^ set(ours)))
    for key, want in ref.items():
        got = ours[key]
        where = f"{path}[{key!r}]"
        if key == "applied_action":
            for agent in (DRONE, CHARGER):
                np.testing.assert_array_equal(want[f"_{agent}"], got[f"_{agent}"], err_msg=where)
                for e in np.flatnonzero(want[f"_{agent}"]):
                    assert tuple(float(v) for v in want[agent][e]) == tuple(got[agent][e]), (where, e)
        elif isinstance(want, dict):
            assert_infos_equal(want, got, where)
        elif want.dtype == object:
            assert got.dtype == object, where
            assert want.tolist() == got.tolist(), where
        else:
            assert want.dtype == got.dtype, (where, want.dtype, got.dtype)
            assert_values_equal(want, got, where)


def assert_values_equal(want: np.ndarray, got: np.ndarray, what: str) -> None:
    """Floats to 1e-12 relative (float32 observations to one float32 ulp); the rest exactly.

    Today both sides are bit-identical; the tolerance only lets the reference be re-tuned
    (e.g. reassociated arithmetic) without failing this test for a 1-ulp difference.
    """
    assert want.dtype == got.dtype, (what, want.dtype, got.dtype)
    if want.dtype == np.float32:
        np.testing.assert_allclose(got, want, rtol=2e-7, atol=1e-7, err_msg=what)
    elif np.issubdtype(want.dtype, np.floating):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12, err_msg=what)
    else:
        np.testing.assert_array_equal(got, want, err_msg=what)


VECTOR_CLASSES = {
    dcm.JOINT_ID: JointVectorEnv,
    dcm.JOINT_DISCRETE_ID: JointDiscreteVectorEnv,
    dcm.JOINT_BOX_ID: JointBoxVectorEnv,
}


def joint_mask_of(env_id: str, info: dict[str, Any]) -> np.ndarray:
    """The (B, 2m) joint mask in a vector info (the adapters move it to ``joint_action_mask``)."""
    return info["action_mask"] if env_id == dcm.JOINT_ID else info["joint_action_mask"]


def adapter_actions(
    env_id: str, rng: np.random.Generator, joint: tuple[np.ndarray, np.ndarray], m: int
) -> Any:
    """Joint actions (a_dis, time) in the action space of ``env_id``: for ``JointDiscrete-v1`` the
    index 3 a_dis + t with a random t; for ``JointBox-v1`` u[0] at the centre of a_dis's interval
    and u[1] drawn beyond [-1, 1] (clipping)."""
    a_dis, times = joint
    if env_id == dcm.JOINT_DISCRETE_ID:
        return a_dis * len(C.DQN_TIMES) + rng.integers(len(C.DQN_TIMES), size=a_dis.shape)
    if env_id == dcm.JOINT_BOX_ID:
        u0 = (a_dis + 0.5) / (2 * m) * 2.0 - 1.0
        return np.stack([u0, rng.uniform(-1.3, 1.3, a_dis.shape)], axis=1).astype(np.float32)
    return joint


def run_against_sync(
    steps: int, seed: int, num_envs: int = 8, env_id: str = dcm.JOINT_ID, **kwargs: Any
) -> dict[str, int]:
    """Step both vector modes of ``env_id`` with the same actions; returns how often each outcome occurred."""
    ref = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="sync", **kwargs)
    ours = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    assert type(ours) is VECTOR_CLASSES[env_id]
    assert ours.single_action_space == ref.single_action_space
    assert ours.action_space == ref.action_space
    assert ours.single_observation_space == ref.single_observation_space
    assert ours.observation_space == ref.observation_space
    m = ours.m
    styles = np.arange(num_envs) % STYLES
    rng = np.random.default_rng(seed)
    obs_ref, info_ref = ref.reset(seed=seed)
    obs, info = ours.reset(seed=seed)
    assert obs.dtype == np.float32
    assert_values_equal(obs_ref, obs, "obs")
    assert_infos_equal(info_ref, info)
    seen: dict[str, int] = {}
    for _ in range(steps):
        sims = [sub.unwrapped.sim for sub in ref.envs]
        joint = joint_actions(rng, joint_mask_of(env_id, info), m, styles, sims)
        actions = adapter_actions(env_id, rng, joint, m)
        *out_ref, info_ref = ref.step(actions)
        *out, info = ours.step(actions)
        for name, want, got in zip(("obs", "reward", "terminated", "truncated"), out_ref, out, strict=True):
            assert_values_equal(want, got, name)
        assert_infos_equal(info_ref, info)
        if env_id != dcm.JOINT_BOX_ID:
            np.testing.assert_array_equal(ours.action_masks(), info["action_mask"])
        if "metrics" in info:
            metrics = info["metrics"]
            ended = info["_metrics"]
            for key in ("success", "truncated"):
                seen[key] = seen.get(key, 0) + int(metrics[key][ended].sum())
            for failure in metrics["failure"][ended]:
                if failure is not None:
                    seen[failure] = seen.get(failure, 0) + 1
    ref.close()
    ours.close()
    return seen


@pytest.mark.parametrize("scenario", ["SA1", "SR2", "SA3", "SR4"])
def test_matches_sync_vector_env_stage_by_stage(scenario: str) -> None:
    seen = run_against_sync(steps=250, seed=11, scenario=scenario)
    for outcome in ("success", "truncated", "depletion", "stranded"):
        assert seen.get(outcome, 0) > 0, (outcome, seen)


@pytest.mark.parametrize("env_id", [dcm.JOINT_DISCRETE_ID, dcm.JOINT_BOX_ID])
@pytest.mark.parametrize("scenario", ["SA1", "SR4"])
def test_adapter_vector_entry_points_match_sync(env_id: str, scenario: str) -> None:
    """``JointDiscrete-v1`` / ``JointBox-v1``: the vector entry point against the sync vector env of
    the single-env wrappers, stage by stage (masks over the adapter's space included)."""
    seen = run_against_sync(steps=200, seed=3, env_id=env_id, scenario=scenario)
    for outcome in ("success", "depletion"):
        assert seen.get(outcome, 0) > 0, (outcome, seen)


def test_adapter_vector_masks_and_options() -> None:
    """Mask shapes and dtypes; reset options and seed lists pass through; ``times`` is honoured."""
    env = gym.make_vec(dcm.JOINT_DISCRETE_ID, num_envs=3, vectorization_mode="vector_entry_point",
                       scenario="SA1", times=(5.0, 7.0))  # fmt: skip
    assert env.single_action_space == gym.spaces.Discrete(2 * env.m * 2)
    obs, info = env.reset(seed=[1, 2, 3], options={"deployment": "SA1/train/004"})
    assert info["action_mask"].shape == (3, 4 * env.m) and info["action_mask"].dtype == np.int8
    assert info["joint_action_mask"].shape == (3, 2 * env.m) and info["joint_action_mask"].dtype == np.int8
    np.testing.assert_array_equal(env.action_masks(), info["action_mask"])
    env.step(np.array([1, 2, 3]))
    box = gym.make_vec(dcm.JOINT_BOX_ID, num_envs=2, vectorization_mode="vector_entry_point", scenario="SA1")
    _, info = box.reset(seed=0)
    assert "action_mask" not in info and not hasattr(box, "action_masks")
    with pytest.raises(InvalidActionError, match="finite"):
        box.step(np.array([[0.0, 0.0], [np.nan, 0.0]], np.float32))
    with pytest.raises(InvalidActionError, match=r"env 1 \(99\)"):
        env.step(np.array([0, 99, 0]))
    with pytest.raises(InvalidActionTypeError, match="integers"):
        env.step(np.zeros(3))


def test_matches_sync_with_sparse_reward_and_test_split() -> None:
    run_against_sync(steps=120, seed=5, num_envs=5, scenario="SA2", split="test", reward="sparse")


def test_matches_sync_with_per_deployment_parameters() -> None:
    """Deployments with different capacities and rates in one batch."""
    base = hand_deployment()
    other = dataclasses.replace(
        base, id="hand/001", params=dataclasses.replace(base.params, capacity=45.0, gamma_c=4.0, gamma_o=1.5)
    )
    seen = run_against_sync(steps=120, seed=2, num_envs=6, deployments=[base, other])
    assert seen.get("success", 0) > 0, seen


def test_metadata_and_make_vec() -> None:
    env = gym.make_vec(dcm.JOINT_ID, num_envs=3, vectorization_mode="vector_entry_point", scenario="SA1")
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert env.num_envs == 3
    obs, info = env.reset(seed=0)
    assert obs.shape == (3, env.single_observation_space.shape[0])
    assert info["action_mask"].shape == (3, 2 * env.m) and info["action_mask"].dtype == np.int8
    assert env.action_masks().dtype == np.int8
    np.testing.assert_array_equal(env.action_masks(), info["action_mask"])
    sample = env.action_space.sample()
    env.step(sample)


def test_same_seed_same_trajectory_and_seed_lists() -> None:
    def trajectory(seed: Any, second: Any = None) -> list[np.ndarray]:
        env = JointVectorEnv(num_envs=4, scenario="SR1")
        obs, info = env.reset(seed=seed)
        if second is not None:
            obs, info = env.reset(seed=second)
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(40):
            obs, r, *_rest, info = env.step(joint_actions(rng, info["action_mask"], env.m, np.zeros(4, int)))
            out += [obs, r]
        return out

    first, again = trajectory(7), trajectory(7)
    for x, y in zip(first, again, strict=True):
        np.testing.assert_array_equal(x, y)
    as_list = trajectory([7, 8, 9, 10])
    for x, y in zip(first, as_list, strict=True):
        np.testing.assert_array_equal(x, y)
    # seed=None on the second reset keeps each env's stream (as the single env does)
    kept = trajectory(7, second=None)
    for x, y in zip(first, kept, strict=True):
        np.testing.assert_array_equal(x, y)
    other = trajectory(8)
    assert not all(np.array_equal(x, y) for x, y in zip(first, other, strict=True))


def test_reset_options_match_sync() -> None:
    """options["deployment"], then autoresets drawing from the stream; reset_mask with seed lists."""
    kwargs = {"scenario": "SA1", "split": "test"}
    ref = gym.make_vec(dcm.JOINT_ID, num_envs=4, vectorization_mode="sync", **kwargs)
    ours = gym.make_vec(dcm.JOINT_ID, num_envs=4, vectorization_mode="vector_entry_point", **kwargs)
    rng = np.random.default_rng(3)
    styles = np.array([0, 3, 0, 3])  # short episodes: several autoresets per env

    def step_both(steps: int, info: dict[str, Any]) -> dict[str, Any]:
        for _ in range(steps):
            actions = joint_actions(rng, info["action_mask"], ours.m, styles)
            *out_ref, info_ref = ref.step(actions)
            *out, info = ours.step(actions)
            for name, want, got in zip(("obs", "reward", "term", "trunc"), out_ref, out, strict=True):
                assert_values_equal(want, got, name)
            assert_infos_equal(info_ref, info)
        return info

    for options in ({"deployment": "SA1/test/003"}, None):
        obs_ref, info_ref = ref.reset(seed=1, options=options)
        obs, info = ours.reset(seed=1, options=options)
        assert_values_equal(obs_ref, obs, "obs")
        assert_infos_equal(info_ref, info)
        if options is not None:
            assert set(ours.sim.deployment_ids[ours.sim.dep]) == {"SA1/test/003"}
        info = step_both(30, info)
    mask = np.array([True, False, True, False])
    obs_ref, info_ref = ref.reset(seed=[20, None, 22, None], options={"reset_mask": mask.copy()})
    obs, info = ours.reset(seed=[20, None, 22, None], options={"reset_mask": mask.copy()})
    assert_values_equal(obs_ref, obs, "obs")
    assert_infos_equal(info_ref, info)
    step_both(30, info)


def test_parallel_vector_env_matches_parallel_envs() -> None:
    """The two-agent batched API equals B ParallelEnvs seeded seed + i with NEXT_STEP autoreset."""
    b, seed = 6, 4
    ours = ParallelVectorEnv(num_envs=b, scenario="SR3")
    refs = [DroneChargerParallelEnv(scenario="SR3") for _ in range(b)]
    obs, infos = ours.reset(seed=seed)
    ref_out = [env.reset(seed=seed + e) for e, env in enumerate(refs)]
    for e, (o, inf) in enumerate(ref_out):
        for agent in (DRONE, CHARGER):
            np.testing.assert_array_equal(obs[agent][e], o[agent])
            np.testing.assert_array_equal(infos[agent]["action_mask"][e], inf[agent]["action_mask"])
    rng = np.random.default_rng(9)
    ended = np.zeros(b, dtype=bool)
    finished_episodes = 0
    for _ in range(120):
        dmask, cmask = infos[DRONE]["action_mask"], infos[CHARGER]["action_mask"]
        a = np.array([rng.choice(np.flatnonzero(dm)) if dm.any() else 1 for dm in dmask])
        ck = np.array([rng.choice(np.flatnonzero(cm)) if cm.any() else 0 for cm in cmask])
        tau, tau_c = rng.uniform(3.0, 9.0, b), rng.uniform(-1.0, 11.0, (b, 1))
        obs, rewards, terms, truncs, infos = ours.step({DRONE: (a, tau), CHARGER: (ck, tau_c)})
        for e, env in enumerate(refs):
            if ended[e]:
                o, inf = env.reset()
                r, term, trunc = 0.0, False, False
            else:
                act = {DRONE: (int(a[e]), float(tau[e])), CHARGER: (int(ck[e]), float(tau_c[e, 0]))}
                o, rs, ts, tr, inf = env.step(act)
                r, term, trunc = rs[DRONE], ts[DRONE], tr[DRONE]
            for agent in (DRONE, CHARGER):
                np.testing.assert_array_equal(obs[agent][e], o[agent])
                np.testing.assert_array_equal(infos[agent]["action_mask"][e], inf[agent]["action_mask"])
                assert rewards[agent][e] == r and terms[agent][e] == term and truncs[agent][e] == trunc
                assert infos[agent]["stepped"][e] == (not ended[e])
                if not ended[e]:
                    assert tuple(infos[agent]["applied_action"][e]) == inf[agent]["applied_action"]
                    assert infos[agent]["case"][e] == inf[agent]["case"]
                if "metrics" in inf[agent]:
                    metrics = infos[agent]["metrics"]
                    assert metrics["_objective"][e]
                    assert {k: metrics[k][e] for k in inf[agent]["metrics"]} == inf[agent]["metrics"]
                    finished_episodes += agent == DRONE
                elif "metrics" in infos[agent]:
                    assert not infos[agent]["metrics"]["_objective"][e]
        ended = terms[DRONE] | truncs[DRONE]
    assert finished_episodes >= b


def test_sampler_replays_single_env_stream_across_refills() -> None:
    sampler = DeploymentSampler(num_envs=3, num_deployments=100, block=3)
    sampler.seed(np.arange(3), [5, 6, 7])
    draws = np.stack([sampler.draw(np.arange(3)) for _ in range(10)], axis=1)
    for e in range(3):
        gen, _ = seeding.np_random(5 + e)
        assert draws[e].tolist() == [int(gen.integers(100)) for _ in range(10)]
    partial = sampler.draw(np.array([1]))
    gen, _ = seeding.np_random(6)
    assert partial.tolist() == [[int(gen.integers(100)) for _ in range(11)][-1]]


def test_single_deployment_draws_nothing() -> None:
    env = ParallelVectorEnv(num_envs=2, deployment="SA1/test/000")
    env.reset(seed=0)
    for _ in range(30):  # always charge at the depot: episodes end by truncation and reset
        env.step({DRONE: (np.zeros(2, int), np.zeros(2)), CHARGER: (np.zeros(2, int), np.zeros(2))})
    assert env.sim.deployment_ids[env.sim.dep].tolist() == ["SA1/test/000"] * 2
    sampler = env._batch.sampler
    assert (sampler.next == sampler.block).all()  # no value was ever taken from a generator


@pytest.mark.parametrize(
    ("actions", "error", "match"),
    [
        ((np.full(2, 99), np.zeros((2, 1))), InvalidActionError, r"env 0 \(99\) must be in \[0, 8\)"),
        ((np.zeros(2), np.zeros((2, 1))), InvalidActionTypeError, "must be integers"),
        (
            (np.zeros(2, int), np.array([[1.0], [np.nan]])),
            InvalidActionError,
            r"env 1 \(nan\) must be finite",
        ),
        ((np.zeros(3, int), np.zeros((3, 1))), InvalidActionError, r"shape \(2,\)"),
        ([np.zeros(2, int)], InvalidActionTypeError, "must be a pair"),
    ],
)
def test_bad_joint_actions_raise(actions: Any, error: type[Exception], match: str) -> None:
    env = JointVectorEnv(num_envs=2, scenario="SA1")
    env.reset(seed=0)
    with pytest.raises(error, match=match):
        env.step(actions)


def test_bad_construction_and_reset_arguments() -> None:
    with pytest.raises(ConfigError, match=r"num_envs \(0\)"):
        JointVectorEnv(num_envs=0, scenario="SA1")
    with pytest.raises(ConfigError, match="render_mode"):
        JointVectorEnv(num_envs=1, scenario="SA1", render_mode="human")
    env = JointVectorEnv(num_envs=2, scenario="SA1")
    with pytest.raises(RuntimeError, match="reset"):
        env.step((np.zeros(2, int), np.zeros((2, 1))))
    with pytest.raises(ConfigError, match=r"seed list length \(3\)"):
        env.reset(seed=[1, 2, 3])
    with pytest.raises(ConfigError, match="reset_mask"):
        env.reset(options={"reset_mask": np.zeros(2, dtype=bool)})
    with pytest.raises(ConfigError, match="SA1/test/000"):
        env.reset(options={"deployment": "SA1/test/000"})  # not in the train split
    with pytest.raises(ConfigError, match="n=10, m=4"):
        env.reset(options={"deployment": "SA2/train/000"})
    par = ParallelVectorEnv(num_envs=2, scenario="SA1")
    par.reset(seed=0)
    with pytest.raises(InvalidActionError, match="missing"):
        par.step({DRONE: (np.zeros(2, int), np.zeros(2))})
    with pytest.raises(InvalidActionError, match=r"discrete action of charger_0 of env 0 \(4\)"):
        par.step({DRONE: (np.zeros(2, int), np.zeros(2)), CHARGER: (np.full(2, 4), np.zeros(2))})
