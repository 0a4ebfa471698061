"""Registered names are verified by re-running (issue 33, item 2).

A heuristic or oracle submitted under a registered name must be what re-running it gives; a
learned one carries the sha256 of its checkpoint per scenario, and ``dcmarl submit --checkpoints
DIR`` re-runs it from those files; the boards mark rows "replayed" vs "replayed + re-run";
distinct seeds come from distinct checkpoints; a stored cell is replaced only with
``--replace``. Every refusal is one line with exit code 2 and leaves the store byte-identical.
All on SA1's test split, with the shipped reference checkpoint of HaDMC.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import io
import json
import pathlib
import shutil

import pytest

from drone_charger_marl.episodes import replay_stages
from drone_charger_marl.errors import SubmissionError
from drone_charger_marl.standard_set import get_deployment
from leaderboard.cli import main
from leaderboard.competitors import get_competitor, registry
from leaderboard.evaluation import checkpoint_index, evaluate, verify_by_rerun
from leaderboard.ranking import build_rows
from leaderboard.store import Store
from leaderboard.submission import write_submission
from leaderboard.table import FORMATS, render
from leaderboard.verify import REPLAYED, RERUN, file_sha256

SCENARIO = "SA1"


# ----------------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def grd() -> dict:
    return evaluate("GRD", [SCENARIO], progress=False)


@pytest.fixture(scope="module")
def opt() -> dict:
    return evaluate("OPT", [SCENARIO], progress=False)


@pytest.fixture(scope="module")
def hadmc() -> dict:
    """HaDMC from its shipped reference checkpoint (what `dcmarl benchmark` submits)."""
    return evaluate("HaDMC", [SCENARIO], progress=False)


@pytest.fixture(scope="module")
def reference() -> pathlib.Path:
    return pathlib.Path(get_competitor("HaDMC").resolve_checkpoint(SCENARIO))


@pytest.fixture()
def db(tmp_path, grd) -> pathlib.Path:
    """A store holding GRD's honest SA1 submission."""
    path = tmp_path / "lb.sqlite"
    assert main(["submit", _write(grd, tmp_path / "grd.json"), "--db", str(path)]) == 0
    return path


def _write(sub: dict, path: pathlib.Path) -> str:
    write_submission(sub, path)
    return str(path)


def _sha(path: pathlib.Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _as(sub: dict, name: str, **fields) -> dict:
    """``sub`` relabelled: another competitor name (kind/knowledge set to the registered ones)."""
    out = copy.deepcopy(sub)
    out["competitor"] = name
    entry = registry().get(name)
    if entry is not None:
        out.update(kind=entry.kind, knowledge=entry.knowledge, version=entry.version)
    out.update(fields)
    return out


def _empty_traces(sub: dict) -> dict:
    """Every trace stopped before its first stage, metrics recomputed (they replay)."""
    out = copy.deepcopy(sub)
    for res in out["results"]:
        for ep in res["episodes"]:
            ep["stages"] = []
            ep["metrics"] = replay_stages(get_deployment(ep["deployment_id"]), [])
    return out


def refused(argv: list[str], db: pathlib.Path, capsys) -> str:
    """Run ``dcmarl`` expecting a refusal: rc 2, one line on stderr, the store byte-identical."""
    before = _sha(db)
    capsys.readouterr()
    assert main([*argv, "--db", str(db)]) == 2
    err = capsys.readouterr().err
    assert err.endswith("\n") and len(err.splitlines()) == 1, err
    assert err.startswith("refused ") and "Traceback" not in err, err
    assert _sha(db) == before
    return err


def accepted(argv: list[str], db: pathlib.Path, capsys) -> str:
    capsys.readouterr()
    assert main([*argv, "--db", str(db)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("accepted "), out
    return out


def _mean_objective(sub: dict) -> float:
    objs = [e["metrics"]["objective"] for e in sub["results"][0]["episodes"]]
    return sum(objs) / len(objs)


def rows_by_name(db: pathlib.Path) -> dict:
    return {r.competitor: r for r in build_rows(Store(db).episodes(), None, n_boot=50)}


# ----------------------------------------------------------------------------------- heuristic / oracle
def test_opt_traces_submitted_as_grd_are_refused(opt, db, tmp_path, capsys):
    err = refused(["submit", _write(_as(opt, "GRD", seed=7), tmp_path / "x.json")], db, capsys)
    assert "SA1/test/000: the trace is not what re-running GRD 1.0 gives (stage 0 is" in err


def test_grd_traces_submitted_as_opt_are_refused(grd, db, tmp_path, capsys):
    err = refused(["submit", _write(_as(grd, "OPT"), tmp_path / "x.json")], db, capsys)
    assert "not what re-running OPT 1.0 gives" in err


def test_a_registered_heuristic_is_submitted_at_its_registered_version(grd, db, tmp_path, capsys):
    err = refused(["submit", _write(_as(grd, "GRD", version="0.9"), tmp_path / "x.json")], db, capsys)
    assert "'version' ('0.9')" in err and "registered version" in err


def test_honest_heuristic_and_oracle_are_replayed_and_re_run(opt, db, tmp_path, capsys):
    out = accepted(["submit", _write(opt, tmp_path / "opt.json")], db, capsys)
    assert f"50 episodes {RERUN}" in out
    rows = rows_by_name(db)
    assert rows["GRD"].verification == rows["OPT"].verification == RERUN
    assert {s.verification for s in Store(db).submissions()} == {RERUN}


# ----------------------------------------------------------------------------------- learned
def test_learned_without_checkpoints_field_is_refused_saying_how_to_produce_it(hadmc, db, tmp_path, capsys):
    legacy = copy.deepcopy(hadmc)
    del legacy["checkpoints"]
    for extra in ([], ["--checkpoints", str(tmp_path)]):
        err = refused(["submit", _write(legacy, tmp_path / "old.json"), *extra], db, capsys)
        assert "'checkpoints' is missing" in err and "dcmarl evaluate HaDMC" in err
    with pytest.raises(SubmissionError, match="'checkpoints' is missing"):
        verify_by_rerun(legacy, registered=registry(), checkpoint_files={})


def test_evaluate_writes_the_sha256_of_the_reference_checkpoint(hadmc, reference):
    assert hadmc["checkpoints"] == {SCENARIO: file_sha256(reference)}
    assert "checkpoints" not in evaluate("GRD", [SCENARIO], progress=False)


def test_empty_traces_with_a_fake_sha_are_refused(hadmc, reference, db, tmp_path, capsys):
    fake = _empty_traces(hadmc)
    fake["checkpoints"] = {SCENARIO: "0" * 64}
    path = _write(fake, tmp_path / "fake.json")
    ckdir = tmp_path / "ck"
    ckdir.mkdir()
    shutil.copy(reference, ckdir / "anything.bin")
    err = refused(["submit", path, "--checkpoints", str(ckdir)], db, capsys)
    assert f"no checkpoint file has the sha256 that 'checkpoints' gives for SA1 ({'0' * 64})" in err
    # the right sha, re-run from the right file: HaDMC does not stop before its first stage
    fake["checkpoints"] = {SCENARIO: file_sha256(reference)}
    err = refused(["submit", _write(fake, tmp_path / "fake2.json"), "--checkpoints", str(ckdir)], db, capsys)
    assert "not what re-running HaDMC 2.0 from the submitted checkpoints gives" in err
    assert "the submission has 0 stages, the re-run 33" in err
    # without --checkpoints nothing can be re-run: a registered learned name is refused (SPEC 8 v1.1)
    err = refused(["submit", path], db, capsys)
    assert "registered learned competitor" in err and "--checkpoints DIR" in err


def test_checkpoints_dir_with_the_right_checkpoint_is_replayed_and_re_run(
    hadmc, reference, db, tmp_path, capsys
):
    ckdir = tmp_path / "ck" / "deeper"  # any file name, any depth
    ckdir.mkdir(parents=True)
    shutil.copy(reference, ckdir / "renamed.weights")
    (tmp_path / "ck" / "notes.txt").write_text("not a checkpoint")
    assert checkpoint_index(tmp_path / "ck")[file_sha256(reference)] == ckdir / "renamed.weights"
    out = accepted(
        ["submit", _write(hadmc, tmp_path / "h.json"), "--checkpoints", str(tmp_path / "ck")], db, capsys
    )
    assert f"50 episodes {RERUN}," in out
    assert rows_by_name(db)["HaDMC"].verification == RERUN


@pytest.mark.parametrize(
    "field, claimed",
    [
        ("train_distribution", "generator"),
        ("env", {"observation": "relative"}),
        ("env", {"reward": "rate"}),
    ],
)
def test_training_fields_other_than_the_checkpoints_are_refused(
    hadmc, reference, db, tmp_path, capsys, field, claimed
):
    """The traces re-run, but the board would show (and key the row by) a training the checkpoint
    did not have: refused, naming the field, the store unchanged."""
    ckdir = tmp_path / "ck"
    ckdir.mkdir()
    shutil.copy(reference, ckdir / "policy.pt")
    relabelled = copy.deepcopy(hadmc)
    relabelled[field] = claimed
    err = refused(
        ["submit", _write(relabelled, tmp_path / "r.json"), "--checkpoints", str(ckdir)], db, capsys
    )
    assert f"submission field {field!r}" in err and "is not what the checkpoints of HaDMC 2.0" in err
    # the same file as evaluate wrote it is accepted
    accepted(["submit", _write(hadmc, tmp_path / "h.json"), "--checkpoints", str(ckdir)], db, capsys)


def _perturbed(reference: pathlib.Path, path: pathlib.Path) -> pathlib.Path:
    """Another valid HaDMC SA1 checkpoint: the reference with noise on every weight matrix."""
    import torch

    state = torch.load(reference, weights_only=True)
    gen = torch.Generator().manual_seed(0)

    def noisy(x):
        if isinstance(x, dict):
            return {k: noisy(v) for k, v in x.items()}
        if isinstance(x, torch.Tensor) and x.is_floating_point() and x.dim() == 2:
            return x + torch.randn(x.shape, generator=gen, dtype=x.dtype)
        return x

    torch.save(noisy(state), path)
    return path


def test_checkpoints_dir_with_a_different_checkpoint_is_refused(hadmc, reference, db, tmp_path, capsys):
    ckdir = tmp_path / "ck"
    ckdir.mkdir()
    other = _perturbed(reference, ckdir / "other.pt")
    path = _write(hadmc, tmp_path / "h.json")
    err = refused(["submit", path, "--checkpoints", str(ckdir)], db, capsys)
    assert "no checkpoint file has the sha256" in err
    # the submission names the other file's sha256: re-run from it, the traces differ
    claims_other = copy.deepcopy(hadmc)
    claims_other["checkpoints"] = {SCENARIO: file_sha256(other)}
    err = refused(
        ["submit", _write(claims_other, tmp_path / "o.json"), "--checkpoints", str(ckdir)], db, capsys
    )
    assert "not what re-running HaDMC 2.0 from the submitted checkpoints gives" in err
    # an ablation's file: its config is another variant's, in one line
    ml = pathlib.Path(get_competitor("HaDMC-ML").resolve_checkpoint(SCENARIO))
    shutil.copy(ml, ckdir / "ml.pt")
    claims_other["checkpoints"] = {SCENARIO: file_sha256(ml)}
    err = refused(
        ["submit", _write(claims_other, tmp_path / "m.json"), "--checkpoints", str(ckdir)], db, capsys
    )
    assert "not trained with HaDMC 2.0's config" in err and "variant='no_ml' (registered: 'full')" in err
    # a file another learner wrote: refused, in one line
    hppo = pathlib.Path(get_competitor("HPPO").resolve_checkpoint(SCENARIO))
    shutil.copy(hppo, ckdir / "hppo.pt")
    claims_other["checkpoints"] = {SCENARIO: file_sha256(hppo)}
    err = refused(
        ["submit", _write(claims_other, tmp_path / "p.json"), "--checkpoints", str(ckdir)], db, capsys
    )
    assert "re-running HaDMC 2.0 from" in err and "failed: CheckpointError" in err


# ----------------------------------------------------------------------------------- distinct seeds
def test_one_checkpoint_submitted_as_two_seeds_is_refused(hadmc, reference, db, tmp_path, capsys):
    ckdir = tmp_path / "ck"
    ckdir.mkdir()
    shutil.copy(reference, ckdir / "SA1.pt")
    accepted(["submit", _write(hadmc, tmp_path / "s0.json"), "--checkpoints", str(ckdir)], db, capsys)
    seed1 = _write(dict(copy.deepcopy(hadmc), seed=1), tmp_path / "s1.json")
    for extra in (["--checkpoints", str(ckdir)], ["--checkpoints", str(ckdir), "--replace"]):
        err = refused(["submit", seed1, *extra], db, capsys)
        assert "the SA1 checkpoint (sha256 " in err and "HaDMC 2.0 (budget cpu, seed 0)" in err
        assert "distinct seeds must come from distinct checkpoints" in err
    # under another version or budget of the same competitor too
    other_budget = _write(dict(copy.deepcopy(hadmc), seed=2, budget="smoke"), tmp_path / "s2.json")
    assert "the SA1 checkpoint" in refused(["submit", other_budget, "--checkpoints", str(ckdir)], db, capsys)


def test_identical_traces_of_an_unregistered_learned_name_under_two_seeds_are_refused(
    hadmc, db, tmp_path, capsys
):
    mine = _as(hadmc, "MyLearner", version="1")
    del mine["checkpoints"]  # optional for an unregistered name
    accepted(["submit", _write(mine, tmp_path / "s0.json")], db, capsys)
    again = dict(
        copy.deepcopy(mine), seed=1, checkpoints={SCENARIO: "1" * 64}
    )  # a claimed sha proves nothing
    err = refused(["submit", _write(again, tmp_path / "s1.json")], db, capsys)
    assert "the SA1/test traces are identical to those stored as MyLearner 1 (budget cpu, seed 0)" in err
    different = _empty_traces(dict(copy.deepcopy(mine), seed=1))
    accepted(["submit", _write(different, tmp_path / "s1b.json")], db, capsys)
    assert rows_by_name(db)["MyLearner"].seeds == (0, 1)


def test_negative_seeds_are_refused(grd, db, tmp_path, capsys):
    err = refused(["submit", _write(dict(copy.deepcopy(grd), seed=-5), tmp_path / "neg.json")], db, capsys)
    assert "'seed' (-5)" in err


# ----------------------------------------------------------------------------------- same key
def test_the_same_key_is_refused_unless_replace(grd, opt, db, tmp_path, capsys):
    first, second = (
        _as(grd, "MyHeuristic", kind="heuristic", version="1"),
        _as(opt, "MyHeuristic", version="1"),
    )
    second["kind"], second["knowledge"] = "heuristic", "rules"
    accepted(["submit", _write(first, tmp_path / "a.json")], db, capsys)
    path = _write(second, tmp_path / "b.json")
    err = refused(["submit", path], db, capsys)
    assert "MyHeuristic 1 (budget -, seed 0) on SA1/test is stored already (#2" in err
    assert "never silently replaces" in err and "--replace" in err
    assert rows_by_name(db)["MyHeuristic"].mean_objective == pytest.approx(_mean_objective(grd))
    out = accepted(["submit", path, "--replace"], db, capsys)
    assert "as #3" in out
    row = rows_by_name(db)["MyHeuristic"]
    assert row.episodes == 50 and row.mean_objective == pytest.approx(_mean_objective(opt))  # replaced
    # an exact duplicate is reported as one, --replace or not, and changes nothing
    for extra in ([], ["--replace"]):
        assert "exact duplicate of stored submission #3" in refused(["submit", path, *extra], db, capsys)


def test_a_registered_heuristic_cell_is_replaced_only_by_its_own_rerun(grd, db, tmp_path, capsys):
    """GRD re-run reproduces GRD's traces only, so its stored cell cannot be replaced by others."""
    err = refused(["submit", _write(_empty_traces(grd), tmp_path / "e.json"), "--replace"], db, capsys)
    assert "not what re-running GRD 1.0 gives" in err


# ----------------------------------------------------------------------------------- boards
@pytest.mark.parametrize("fmt", FORMATS)
def test_every_board_marks_replayed_and_re_run_rows(hadmc, opt, db, tmp_path, capsys, fmt):
    accepted(["submit", _write(opt, tmp_path / "opt.json")], db, capsys)
    probe = _as(hadmc, "Probe-1")  # an unregistered learned name: nothing to re-run, replayed only
    del probe["checkpoints"]
    accepted(["submit", _write(probe, tmp_path / "h.json")], db, capsys)
    rows = build_rows(Store(db).episodes(), None, n_boot=50)
    out = render(rows, fmt)
    want = {"GRD": RERUN, "OPT": RERUN, "Probe-1": REPLAYED}
    if fmt == "rich":
        from rich.console import Console

        console = Console(record=True, width=400, file=io.StringIO())
        console.print(out)
        lines = console.export_text().splitlines()
        for name, mark in want.items():
            (line,) = [ln for ln in lines if f" {name} " in ln and "│" in ln and "%" in ln]
            assert f" {mark} " in line and (mark == RERUN or RERUN not in line)
    elif fmt == "markdown":
        head, _, *body = [ln for ln in out.splitlines() if ln.startswith("|")]
        cells = [c.strip() for c in head.strip("|").split("|")]
        got = {}
        for line in body:
            row = dict(zip(cells, (c.strip() for c in line.strip("|").split("|"))))
            got[row["competitor"].removesuffix(" †")] = row["verified"]
        assert got == want
    elif fmt == "csv":
        got = {r["competitor"]: r["verification"] for r in csv.DictReader(io.StringIO(out))}
        assert got == want
    elif fmt == "json":
        got = {r["competitor"]: r["verification"] for r in json.loads(out)["rows"]}
        assert got == want
    else:
        assert out.count(f"<td>{RERUN}</td>") == 2 and out.count(f"<td>{REPLAYED}</td>") == 1
    assert RERUN in "".join(json.loads(render(rows, "json"))["notes"])


def test_an_impersonating_file_never_changes_the_re_run_row(hadmc, opt, reference, db, tmp_path, capsys):
    """OPT's traces, or empty ones, under HaDMC (seed 1, a fake sha) are refused without and with
    --checkpoints; the re-run row keeps its seeds and its score."""
    ckdir = tmp_path / "ck"
    ckdir.mkdir()
    shutil.copy(reference, ckdir / "SA1.pt")
    accepted(["submit", _write(hadmc, tmp_path / "s0.json"), "--checkpoints", str(ckdir)], db, capsys)
    before = rows_by_name(db)["HaDMC"]
    for fake in (_empty_traces(dict(copy.deepcopy(hadmc), seed=1)), _as(opt, "HaDMC", seed=1, budget="cpu")):
        fake["checkpoints"] = {SCENARIO: "2" * 64}
        path = _write(fake, tmp_path / "fake.json")
        refused(["submit", path], db, capsys)
        refused(["submit", path, "--checkpoints", str(ckdir)], db, capsys)
    rows = [r for r in build_rows(Store(db).episodes(), None, n_boot=50) if r.competitor == "HaDMC"]
    assert len(rows) == 1 and rows[0].verification == RERUN and rows[0].seeds == (0,)
    assert rows[0].mean_objective == before.mean_objective
