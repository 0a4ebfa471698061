"""The training distribution, declared (issue 32, item 6): training on fresh deployments of the
scenario's own generator, with seeds provably disjoint from the standard set's; the held-out
evaluation deployments unchanged; the choice recorded in the submission."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.common.splits import train_eval_split
from drone_charger_marl import constants as C
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.generation import generate_deployment, is_feasible
from drone_charger_marl.standard_set import (
    GENERATOR_SEED_BASE,
    GENERATOR_SEED_STRIDE,
    deployment_seed,
    generator_deployments,
    generator_seed,
    load_deployments,
)


def test_generator_seeds_are_disjoint_from_the_standard_sets() -> None:
    """Proof by enumeration: the standard set is finite (8 scenarios x (100 + 50) seeds, the
    closed form of ``deployment_seed``, and the seeds the shipped files carry), every one of its
    seeds is below GENERATOR_SEED_BASE, and every generator seed is at or above it; the
    scenarios' generator ranges do not overlap either, and all fit a numpy seed."""
    standard = {
        deployment_seed(s, p, k) for s in C.SCENARIOS for p in C.SPLITS for k in range(C.SPLIT_SIZES[p])
    }
    shipped = {d.seed for s in C.SCENARIOS for p in C.SPLITS for d in load_deployments(s, p)}
    assert shipped == standard and len(standard) == 8 * 150
    assert max(standard) == 810_049 < GENERATOR_SEED_BASE
    ranges = [(generator_seed(s, 0), generator_seed(s, GENERATOR_SEED_STRIDE - 1)) for s in C.SCENARIOS]
    assert min(lo for lo, _ in ranges) == GENERATOR_SEED_BASE
    assert all(hi < lo for (_, hi), (lo, _) in zip(ranges, ranges[1:]))  # ascending, no overlap
    assert max(hi for _, hi in ranges) < 2**32
    for bad in (-1, GENERATOR_SEED_STRIDE, 1.0, True):
        with pytest.raises(ConfigError, match=r"index \(.*\) must be an integer in \[0, 10000000\)"):
            generator_seed("SA1", bad)


@pytest.mark.parametrize("scenario", ["SA1", "SR2"])
def test_generator_deployments_are_the_scenarios_own_and_new(scenario: str) -> None:
    kind, n, m = C.SCENARIO_SIZES[scenario]
    deps = generator_deployments(scenario, 30)
    assert [d.id for d in deps[:2]] == [f"{scenario}/generator/0000000", f"{scenario}/generator/0000001"]
    assert all((d.type, d.n, d.m, d.scenario) == (kind, n, m, scenario) for d in deps)
    assert all(is_feasible(d) for d in deps)
    again = generate_deployment(kind, n, m, generator_seed(scenario, 7))
    assert np.array_equal(again.poi_xy, deps[7].poi_xy) and np.array_equal(again.cp_xy, deps[7].cp_xy)
    assert [d.to_dict() for d in generator_deployments(scenario, 5, start=25)] == [
        d.to_dict() for d in deps[25:]
    ]
    standard = [d.poi_xy.tobytes() for p in C.SPLITS for d in load_deployments(scenario, p)]
    layouts = [d.poi_xy.tobytes() for d in deps]
    assert not set(layouts) & set(standard) and len(set(layouts)) == len(layouts)


def test_train_eval_split_options() -> None:
    train = load_deployments("SA1", "train")
    deps, held_out = train_eval_split("SA1", 20)
    assert deps == train[:80] and held_out == train[80:]  # the default: as it always was
    gen, held_out_gen = train_eval_split("SA1", 20, "generator", 12)
    assert held_out_gen == held_out  # policy.pt is chosen on the same deployments
    assert [d.id for d in gen] == [d.id for d in generator_deployments("SA1", 12)]
    with pytest.raises(
        ConfigError, match=r"train_distribution \('fresh'\) must be one of \['split', 'generator'\]"
    ):
        train_eval_split("SA1", 20, "fresh")
    with pytest.raises(ConfigError, match=r"generator_deployments \(0\) must be a positive integer"):
        train_eval_split("SA1", 20, "generator", 0)
    with pytest.raises(ConfigError, match=r"count \(0\) must be an integer >= 1"):
        generator_deployments("SA1", 0)
