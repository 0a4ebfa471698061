"""Submissions: honest ones are accepted, every kind of tampering is refused with one clear
line and leaves the store (and so the leaderboard) exactly as it was."""

from __future__ import annotations

import copy
import json
import math

import pytest

from drone_charger_marl.errors import SubmissionError
from drone_charger_marl.standard_set import load_deployments
from leaderboard.commands import submit_file
from leaderboard.competitors import registry
from leaderboard.evaluation import evaluate
from leaderboard.store import Store
from leaderboard.submission import parse_submission, read_submission, write_submission
from leaderboard.verify import verify_submission

SCENARIOS = ["SA1", "SR1"]


@pytest.fixture(scope="module")
def honest() -> dict:
    return evaluate("GRD", SCENARIOS, "test", seed=0, progress=False)


@pytest.fixture()
def store(tmp_path, honest) -> Store:
    st = Store(tmp_path / "lb.sqlite")
    st.add(verify_submission(honest))
    return st


def observed_stage(sub: dict) -> tuple[int, int]:
    """(episode, stage) of the first observation of the first SA1 episode."""
    stages = sub["results"][0]["episodes"][0]["stages"]
    return 0, next(k for k, s in enumerate(stages) if s["drone_0"][0] == 1)


def test_honest_submission_replays_to_its_claims(honest):
    v = verify_submission(honest)
    assert len(v.episodes) == 50 * len(SCENARIOS)
    assert v.scenarios == SCENARIOS
    claimed = {
        e["deployment_id"]: e["metrics"]["objective"] for r in honest["results"] for e in r["episodes"]
    }
    assert all(claimed[e.deployment_id] == e.metrics["objective"] for e in v.episodes)
    assert v.kind == "heuristic"


def test_json_round_trip_is_accepted(tmp_path, honest):
    path = tmp_path / "grd.json"
    write_submission(honest, path)
    assert verify_submission(read_submission(path)).digest == verify_submission(honest).digest


def _inflate(s):
    s["results"][0]["episodes"][5]["metrics"]["objective"] *= 1 + 1e-6


def _edit_trace(s):
    ep, k = observed_stage(s)
    s["results"][0]["episodes"][ep]["stages"][k]["drone_0"][1] = 4.5  # observe shorter than GRD did


def _drop_deployment(s):
    s["results"][1]["episodes"].pop(17)


def _unknown_deployment(s):
    s["results"][0]["episodes"][2]["deployment_id"] = "SA1/test/050"


def _train_deployment(s):
    s["results"][0]["episodes"][2]["deployment_id"] = "SA1/train/002"


def _duplicate_deployment(s):
    s["results"][0]["episodes"][3] = copy.deepcopy(s["results"][0]["episodes"][4])


def _bad_discrete(s):
    s["results"][0]["episodes"][0]["stages"][0]["charger_0"][0] = 99


def _bad_stage_shape(s):
    s["results"][0]["episodes"][0]["stages"][0] = {"drone_0": [1, 7.0]}


def _string_action(s):
    s["results"][0]["episodes"][0]["stages"][0]["drone_0"] = ["1", 7.0]


def _extra_stage(s):
    s["results"][0]["episodes"][0]["stages"].append({"drone_0": [1, 0.0], "charger_0": [0, 0.0]})


def _wrong_spec(s):
    s["spec"] = "v2"


def _wrong_format(s):
    s["format"] = "someone-else/submission"


def _nan_stage(s):
    s["results"][0]["episodes"][0]["stages"][0]["drone_0"][1] = math.nan


def _inf_metric(s):
    s["results"][1]["episodes"][0]["metrics"]["total_time"] = math.inf


def _nan_extra_field(s):
    s["env"] = {"lr": math.nan}


def _missing_metric(s):
    del s["results"][0]["episodes"][0]["metrics"]["waiting_time"]


def _bool_as_objective(s):
    s["results"][0]["episodes"][0]["metrics"]["objective"] = True


def _claim_success(s):
    ep = next(e for e in s["results"][1]["episodes"] if not e["metrics"]["success"])
    ep["metrics"]["success"] = True


def _unknown_scenario(s):
    s["results"][0]["scenario"] = "SA9"


def _split_twice(s):
    s["results"].append(copy.deepcopy(s["results"][0]))


def _oracle_posing(s):
    s["kind"] = "learned"


def _no_results(s):
    s["results"] = []


def _seed_string(s):
    s["seed"] = "0"


def _unknown_budget(s):
    s["budget"] = "huge"


TAMPERING = {
    "inflated score": (_inflate, "claimed objective"),
    "edited trace": (_edit_trace, "not reproduced by the replay"),
    "missing deployment": (_drop_deployment, "missing: SR1/test/017"),
    "unknown deployment": (_unknown_deployment, "unknown deployment ('SA1/test/050')"),
    "deployment of another split": (_train_deployment, "unknown deployment ('SA1/train/002')"),
    "deployment twice": (_duplicate_deployment, "appears twice"),
    "malformed stage (discrete out of range)": (_bad_discrete, "must be in [0, 4)"),
    "malformed stage (keys)": (_bad_stage_shape, "must be an object with keys"),
    "malformed stage (type)": (_string_action, "must be an integer"),
    "stage after the end": (_extra_stage, "already ended"),
    "wrong spec": (_wrong_spec, "'spec' ('v2') must be 'v1'"),
    "wrong format": (_wrong_format, "'format'"),
    "NaN in a stage": (_nan_stage, "NaN or infinite"),
    "inf in a metric": (_inf_metric, "NaN or infinite"),
    "NaN in an extra field": (_nan_extra_field, "submission.env.lr"),
    "missing metric": (_missing_metric, "['waiting_time'] are missing"),
    "bool as objective": (_bool_as_objective, "claimed objective (True)"),
    "claimed success of a failure": (_claim_success, "claimed success"),
    "unknown scenario": (_unknown_scenario, "'SA9'"),
    "split named twice": (_split_twice, "named twice"),
    "kind contradicts the registry": (_oracle_posing, "contradicts the registered competitor"),
    "no results": (_no_results, "'results'"),
    "seed not an integer": (_seed_string, "'seed' ('0')"),
    "unknown budget": (_unknown_budget, "'budget' ('huge')"),
}


@pytest.mark.parametrize("case", list(TAMPERING))
def test_tampered_submission_is_refused_and_store_unchanged(case, honest, store):
    tamper, expected = TAMPERING[case]
    before = store.snapshot()
    sub = copy.deepcopy(honest)
    tamper(sub)
    with pytest.raises(SubmissionError) as err:  # checked against the registry, as `dcmarl submit` does
        store.add(verify_submission(sub, registered=registry()))
    message = str(err.value)
    assert expected in message
    assert "\n" not in message
    assert store.snapshot() == before


def test_nan_in_json_text_is_refused():
    with pytest.raises(SubmissionError, match="NaN"):
        parse_submission('{"format": "drone-charger-marl/submission", "x": NaN}')
    with pytest.raises(SubmissionError, match="Infinity"):
        parse_submission('{"x": -Infinity}')
    with pytest.raises(SubmissionError, match="not valid JSON"):
        parse_submission("{'single': 'quotes'}")
    with pytest.raises(SubmissionError, match="must be a JSON object"):
        parse_submission("[1, 2]")


def test_exact_duplicate_is_refused_even_with_new_extra_fields(honest, store):
    before = store.snapshot()
    again = copy.deepcopy(honest)
    again["created"] = "another day"
    again["env"] = {"note": "resubmitted"}
    with pytest.raises(SubmissionError, match="exact duplicate of stored submission #1"):
        store.add(verify_submission(again))
    assert store.snapshot() == before


def test_another_seed_is_a_new_submission(honest, store):
    other = copy.deepcopy(honest)
    other["seed"] = 1
    assert store.add(verify_submission(other)) == 2
    assert [s.seed for s in store.submissions()] == [0, 1]


def test_abandoned_trace_counts_as_a_failure(honest, tmp_path):
    """A trace that stops early (GRD giving up) replays as a failure with objective 0."""
    sub = copy.deepcopy(honest)
    ep = sub["results"][0]["episodes"][0]
    ep["stages"] = ep["stages"][:3]
    with pytest.raises(SubmissionError, match="claimed objective"):
        verify_submission(sub)  # the original claims no longer hold
    d = load_deployments("SA1", "test")[0]
    from drone_charger_marl.episodes import replay_stages

    ep["metrics"] = replay_stages(d, ep["stages"])
    v = verify_submission(sub)
    first = next(e for e in v.episodes if e.deployment_id == d.id)
    assert first.metrics["objective"] == 0.0 and first.metrics["success"] is False
    assert first.metrics["failure"] == "abandoned"


def test_extra_fields_are_kept(honest, tmp_path):
    sub = copy.deepcopy(honest)
    sub["env"] = {"paper_url": "https://example.org"}
    sub["results"][0]["episodes"][0]["metrics"]["my_metric"] = 3
    st = Store(tmp_path / "x.sqlite")
    sub_id = st.add(verify_submission(sub))
    doc = st.document(sub_id)
    assert doc["env"]["paper_url"] == "https://example.org"
    assert doc["results"][0]["episodes"][0]["metrics"]["my_metric"] == 3


def test_cli_refusal_is_one_line_without_traceback(tmp_path, honest, capsys):
    from leaderboard.cli import main

    good, bad = tmp_path / "good.json", tmp_path / "bad.json"
    write_submission(honest, good)
    tampered = copy.deepcopy(honest)
    _inflate(tampered)
    write_submission(tampered, bad)
    db = str(tmp_path / "cli.sqlite")
    assert main(["submit", str(good), "--db", db]) == 0
    before = Store(db).snapshot()
    assert main(["submit", str(bad), "--db", db]) == 2
    assert main(["submit", str(good), "--db", db]) == 2  # exact duplicate
    assert main(["submit", str(tmp_path / "missing.json"), "--db", db]) == 2
    (tmp_path / "garbage.json").write_bytes(b"\xff\xfe not json")
    assert main(["submit", str(tmp_path / "garbage.json"), "--db", db]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and all(line.startswith("refused ") for line in err)
    assert "Traceback" not in "".join(err)
    assert Store(db).snapshot() == before


def test_submit_file_message_names_the_scores(tmp_path, honest):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(honest))
    ok, msg = submit_file(Store(tmp_path / "db.sqlite"), str(path))
    assert ok and "100 episodes replayed" in msg and "GRD 1.0" in msg


def test_the_registered_kind_is_checked_against_the_registry_the_caller_passes(honest, tmp_path):
    """The referee imports no registry: a bare ``verify_submission`` treats every name as
    unregistered, and ``dcmarl submit`` (``submit_file``) passes the registry."""
    posing = copy.deepcopy(honest)
    _oracle_posing(posing)
    assert verify_submission(posing).kind == "learned"
    with pytest.raises(SubmissionError, match="contradicts the registered competitor 'GRD'"):
        verify_submission(posing, registered=registry())
    path = tmp_path / "posing.json"
    write_submission(posing, path)
    ok, message = submit_file(Store(tmp_path / "lb.sqlite"), str(path))
    assert not ok and "contradicts the registered competitor 'GRD'" in message
