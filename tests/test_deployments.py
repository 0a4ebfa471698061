"""SPEC 2: generators, feasibility, the shipped standard set and its file format."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import drone_charger_marl as dcm
from drone_charger_marl import constants as C
from drone_charger_marl.deployment import Deployment, clockwise_angle
from drone_charger_marl.errors import ConfigError, DeploymentError, UnknownNameError
from drone_charger_marl.standard_set import build_split, data_dir, dumps_split, file_name


@pytest.mark.parametrize("scenario", C.SCENARIOS)
@pytest.mark.parametrize("split", C.SPLITS)
def test_generator_reproduces_shipped_files_byte_for_byte(scenario, split):
    shipped = (data_dir() / file_name(scenario, split)).read_text()
    assert dumps_split(build_split(scenario, split)) == shipped


@pytest.mark.parametrize("scenario", C.SCENARIOS)
def test_standard_set_follows_spec(scenario):
    kind, n, m = C.SCENARIO_SIZES[scenario]
    for split in C.SPLITS:
        deps = dcm.load_deployments(scenario, split)
        assert len(deps) == C.SPLIT_SIZES[split]
        assert [d.id for d in deps] == [f"{scenario}/{split}/{k:03d}" for k in range(len(deps))]
        for d in deps:
            assert (d.n, d.m, d.type) == (n, m, kind)
            assert dcm.is_feasible(d)
            assert tuple(d.cp_xy[0]) == (500.0, 500.0)
            dist = np.linalg.norm(d.poi_xy[:, None] - d.poi_xy[None], axis=-1)
            np.fill_diagonal(dist, np.inf)
            assert dist.min() >= 0.5 * 1000 / math.sqrt(n)
            angles = [clockwise_angle(x, y, (500, 500)) for x, y in d.poi_xy]
            assert angles == sorted(angles)
            assert set(d.tau_max.tolist()) <= {6.0, 7.0, 8.0} and (d.tau_min == 4.0).all()
            if kind == "A":
                near = np.linalg.norm(d.cp_xy[1:, None] - d.poi_xy[None], axis=-1).min(axis=1)
                assert (near <= 30.0 + 1e-3).all()


def test_ids_are_unique_across_the_set():
    ids = [d.id for s in C.SCENARIOS for p in C.SPLITS for d in dcm.load_deployments(s, p)]
    assert len(ids) == len(set(ids)) == 8 * 150


def test_round_trip_and_lookup():
    d = dcm.load_deployments("SR3", "test")[7]
    assert dcm.Deployment.from_dict(d.to_dict()) == d
    assert dcm.get_deployment("SR3/test/007") == d
    with pytest.raises(UnknownNameError, match="SR3/test/999"):
        dcm.get_deployment("SR3/test/999")


def test_same_seed_same_deployment():
    a = dcm.generate_deployment("R", 15, 5, seed=123)
    b = dcm.generate_deployment("R", 15, 5, seed=123)
    c = dcm.generate_deployment("R", 15, 5, seed=124)
    assert a == b and a != c


def test_infeasible_deployment_detected():
    d = dcm.load_deployments("SA1", "test")[0].to_dict()
    d["charging_points"] = d["charging_points"][:1]
    d["pois"][0] = {"x": 999.0, "y": 999.0, "tau_min": 4.0, "tau_max": 8.0}  # corner: no way back
    d["pois"] = sorted(d["pois"], key=lambda p: clockwise_angle(p["x"], p["y"], (500, 500)))
    assert not dcm.is_feasible(Deployment.from_dict(d, feasible=False))
    with pytest.raises(DeploymentError, match="infeasible"):
        Deployment.from_dict(d)


@pytest.mark.parametrize(
    ("edit", "field", "rule"),
    [
        (lambda d: d["pois"][2].pop("tau_max"), "pois[2].tau_max", "missing"),
        (lambda d: d["pois"][1].update(x=1e9), "pois[1].x", "must lie in"),
        (lambda d: d["pois"][0].update(tau_max=1.0), "pois[0].tau_max", ">= tau_min"),
        (lambda d: d["pois"][0].update(y=float("nan")), "pois[0].y", "finite"),
        (lambda d: d["charging_points"][0].update(x=1.0), "charging_points[0]", "depot"),
        (lambda d: d.update(type="Z"), "type", "'A' or 'R'"),
        (lambda d: d["pois"].reverse(), "pois", "visiting order"),
        (lambda d: d["params"].update(capacity=-1), "params", "capacity"),
    ],
)
def test_malformed_deployment_file_names_file_field_rule(tmp_path, edit, field, rule):
    raw = [x.to_dict() for x in dcm.load_deployments("SA1", "test")[:2]]
    edit(raw[1])
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(DeploymentError) as info:
        dcm.load_deployment_file(path)
    msg = str(info.value)
    assert str(path) in msg and field in msg and rule in msg


def test_bad_json_file(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text("[{")
    with pytest.raises(DeploymentError, match="broken.json"):
        dcm.load_deployment_file(path)


def test_bad_generator_arguments():
    with pytest.raises(ConfigError, match="kind"):
        dcm.generate_deployment("Q", 10, 4, seed=0)
    with pytest.raises(ConfigError, match="m"):
        dcm.generate_deployment("A", 3, 8, seed=0)
    with pytest.raises(ConfigError, match="capacity"):
        dcm.PhysicalParams(capacity=0.0)
    with pytest.raises(UnknownNameError, match="SA9"):
        dcm.load_deployments("SA9")
