"""The SQLite store: one transaction per submission (a failure or a kill mid-insert leaves
it exactly as before) and concurrent submitters that do not corrupt it."""

from __future__ import annotations

import copy
import dataclasses
import json
import multiprocessing
import pathlib
import re
import sqlite3
import subprocess
import sys
import textwrap

import pytest

from drone_charger_marl.errors import SubmissionError
from leaderboard import store as store_mod
from leaderboard.evaluation import evaluate
from leaderboard.store import Store, default_db_path
from leaderboard.submission import write_submission
from leaderboard.verify import verify_submission


@pytest.fixture(scope="module")
def sub() -> dict:
    return evaluate("GRD", ["SA1", "SA2"], "test", seed=0, progress=False)


def with_seed(sub: dict, seed: int) -> dict:
    out = copy.deepcopy(sub)
    out["seed"] = seed
    return out


def integrity(path: pathlib.Path) -> str:
    con = sqlite3.connect(path)
    try:
        return con.execute("PRAGMA integrity_check").fetchone()[0]
    finally:
        con.close()


def test_add_and_read_back(tmp_path, sub):
    st = Store(tmp_path / "a" / "lb.sqlite")
    assert st.submissions() == [] and st.episodes() == []
    sub_id = st.add(verify_submission(sub))
    (s,) = st.submissions()
    assert (s.id, s.competitor, s.version, s.kind, s.seed, s.verified) == (
        sub_id,
        "GRD",
        "1.0",
        "heuristic",
        0,
        True,
    )
    eps = st.episodes()
    assert len(eps) == 100 and {e["scenario"] for e in eps} == {"SA1", "SA2"}
    assert st.episodes("train") == []
    assert st.document(sub_id)["competitor"] == "GRD"
    with pytest.raises(SubmissionError, match="not in the store"):
        st.document(999)


def test_exception_mid_insert_rolls_back(tmp_path, sub, monkeypatch):
    st = Store(tmp_path / "lb.sqlite")
    st.add(verify_submission(sub))
    before = st.snapshot()
    real = store_mod._episode_rows

    def broken(sub_id, verified):
        for k, row in enumerate(real(sub_id, verified)):
            if k == 60:
                raise KeyboardInterrupt("interrupted mid-insert")
            yield row

    monkeypatch.setattr(store_mod, "_episode_rows", broken)
    with pytest.raises(KeyboardInterrupt):
        st.add(verify_submission(with_seed(sub, 1)))
    assert st.snapshot() == before
    monkeypatch.setattr(store_mod, "_episode_rows", real)
    assert st.add(verify_submission(with_seed(sub, 1))) == 2  # the lock was released


KILLER = textwrap.dedent(
    """
    import os, signal, sys
    from leaderboard import store as store_mod
    from leaderboard.store import Store
    from leaderboard.submission import read_submission
    from leaderboard.verify import verify_submission

    real = store_mod._episode_rows
    def dying(sub_id, verified):
        for k, row in enumerate(real(sub_id, verified)):
            if k == 50:
                os.kill(os.getpid(), signal.SIGKILL)
            yield row
    store_mod._episode_rows = dying
    Store(sys.argv[1]).add(verify_submission(read_submission(sys.argv[2])))
    """
)


def test_killed_mid_insert_leaves_store_as_before(tmp_path, sub):
    db = tmp_path / "lb.sqlite"
    st = Store(db)
    st.add(verify_submission(sub))
    before = st.snapshot()
    path = tmp_path / "seed1.json"
    write_submission(with_seed(sub, 1), path)
    proc = subprocess.run(
        [sys.executable, "-c", KILLER, str(db), str(path)], capture_output=True, timeout=120
    )
    assert proc.returncode == -9, proc.stderr.decode()
    assert st.snapshot() == before  # the hot journal is rolled back on the next open
    assert integrity(db) == "ok"
    assert st.add(verify_submission(with_seed(sub, 1))) == 2


def _submit_worker(args: tuple[str, str]) -> str:
    db, path = args
    from leaderboard.commands import submit_file

    ok, msg = submit_file(Store(db), path)
    return ("ok " if ok else "refused ") + msg


def test_concurrent_submitters(tmp_path, sub):
    """Six processes at once: four distinct seeds, two copies of seed 0; four are stored."""
    db = str(tmp_path / "lb.sqlite")
    paths = []
    for k, seed in enumerate([0, 1, 2, 3, 0, 0]):
        p = tmp_path / f"s{k}.json"
        write_submission(with_seed(sub, seed), p)
        paths.append(str(p))
    with multiprocessing.get_context("spawn").Pool(4) as pool:
        out = pool.map(_submit_worker, [(db, p) for p in paths])
    assert sum(o.startswith("ok ") for o in out) == 4
    assert sum("exact duplicate" in o for o in out) == 2
    st = Store(db)
    assert sorted(s.seed for s in st.submissions()) == [0, 1, 2, 3]
    assert len(st.episodes()) == 4 * 100
    assert integrity(pathlib.Path(db)) == "ok"


def test_default_path_and_env_override(tmp_path, monkeypatch):
    monkeypatch.delenv("DCMARL_DB", raising=False)
    assert default_db_path().name == "leaderboard.sqlite"
    assert "drone-charger-marl" in str(default_db_path())
    monkeypatch.setenv("DCMARL_DB", str(tmp_path / "x.sqlite"))
    assert default_db_path() == tmp_path / "x.sqlite"
    assert Store().path == tmp_path / "x.sqlite"


def test_document_is_stored_as_received(tmp_path, sub):
    st = Store(tmp_path / "lb.sqlite")
    sub_id = st.add(verify_submission(sub))
    assert st.document(sub_id) == json.loads(json.dumps(sub))


def test_writer_waits_for_a_held_lock(tmp_path, sub):
    """A submitter that meets another's open transaction waits (busy timeout), then stores."""
    db = tmp_path / "lb.sqlite"
    st = Store(db)
    st.add(verify_submission(sub))
    path = tmp_path / "seed1.json"
    write_submission(with_seed(sub, 1), path)
    holder = sqlite3.connect(db, isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")
    code = (
        "import sys; from leaderboard.commands import submit_file; from leaderboard.store import Store; "
        "ok, msg = submit_file(Store(sys.argv[1]), sys.argv[2]); print(msg); sys.exit(0 if ok else 1)"
    )
    proc = subprocess.Popen([sys.executable, "-c", code, str(db), str(path)], stdout=subprocess.PIPE)
    try:
        with pytest.raises(subprocess.TimeoutExpired):
            proc.wait(timeout=3.0)  # blocked behind the held lock
    finally:
        holder.execute("COMMIT")
        holder.close()
    assert proc.wait(timeout=60) == 0
    assert sorted(s.seed for s in st.submissions()) == [0, 1]


def _learned(sub: dict, seed: int, sha: str) -> dict:
    """``sub`` as an unregistered learned competitor's, with a claimed checkpoint per scenario."""
    out = with_seed(sub, seed)
    out.update(competitor="Mine", kind="learned", knowledge="none", budget="smoke")
    out["checkpoints"] = {s: sha for s in ("SA1", "SA2")}
    return out


def test_the_store_keys_cells_and_keeps_distinct_seeds_distinct(tmp_path, sub):
    st = Store(tmp_path / "lb.sqlite")
    st.add(verify_submission(_learned(sub, 0, "a" * 64)))
    before = (tmp_path / "lb.sqlite").read_bytes()
    cases = {
        "same key": (
            _learned(sub, 0, "b" * 64),
            "Mine 1.0 (budget smoke, training split, seed 0) on SA1/test is stored already",
        ),
        "same checkpoint": (_learned(sub, 1, "a" * 64), "the SA1 checkpoint (sha256 aaaaaaaaaaaa...)"),
        "same traces": (_learned(sub, 1, "b" * 64), "the SA1/test traces are identical"),
    }
    for case, (doc, message) in cases.items():
        v = verify_submission(doc)
        if case == "same key":
            v = dataclasses.replace(v, digest="0" * 64)  # the same key with other content
        with pytest.raises(SubmissionError, match=re.escape(message)):
            st.add(v)
        assert (tmp_path / "lb.sqlite").read_bytes() == before, case
    # a re-run submission may repeat traces (its checkpoints were proven distinct)
    rerun = dataclasses.replace(
        verify_submission(_learned(sub, 1, "b" * 64)), verification="replayed + re-run"
    )
    assert st.add(rerun) == 2
    assert [s.verification for s in st.submissions()] == ["replayed", "replayed + re-run"]
    with pytest.raises(SubmissionError, match="verification"):
        st.add(dataclasses.replace(rerun, verification="trust me"))


def test_a_store_of_schema_2_is_read_as_replayed_and_migrated_with_its_digests(tmp_path, sub):
    path = tmp_path / "old.sqlite"
    Store(path).add(verify_submission(_learned(sub, 0, "a" * 64)))
    con = sqlite3.connect(path)
    con.execute("ALTER TABLE submissions DROP COLUMN verification")
    con.execute("ALTER TABLE submissions DROP COLUMN training")
    con.execute("DROP TABLE checkpoints")
    con.execute("DROP TABLE traces")
    con.execute("UPDATE meta SET value = '2' WHERE key = 'schema'")
    con.commit()
    con.close()
    st = Store(path)
    before = path.read_bytes()
    assert [s.verification for s in st.submissions()] == ["replayed"]
    assert {e["verification"] for e in st.episodes()} == {"replayed"}
    assert path.read_bytes() == before  # reading never migrates
    for doc, message in (
        (_learned(sub, 1, "a" * 64), "SA1 checkpoint"),
        (_learned(sub, 1, "b" * 64), "traces"),
    ):
        with pytest.raises(SubmissionError, match=message):  # the migration filled both tables
            st.add(verify_submission(doc))
        assert path.read_bytes() == before  # a refused write leaves it unmigrated
    st.add(verify_submission(with_seed(sub, 0)))
    con = sqlite3.connect(path)
    assert con.execute("SELECT value FROM meta WHERE key = 'schema'").fetchone() == (
        store_mod.SCHEMA_VERSION,
    )
    assert con.execute("SELECT COUNT(*) FROM traces").fetchone() == (4,)
    con.close()


def test_a_learned_row_is_keyed_by_its_training(tmp_path, sub):
    """The same competitor, version, budget and seed trained on another distribution or with other env
    options is another cell key (stored beside the first) and another board row, in every format."""
    from leaderboard.ranking import build_rows
    from leaderboard.table import render

    st = Store(tmp_path / "lb.sqlite")
    st.add(verify_submission(_learned(sub, 0, "a" * 64)))
    generator = _learned(sub, 0, "b" * 64)
    generator.update(train_distribution="generator", env={"observation": "relative", "reward": "rate"})
    # other content (the digest covers who, budget, seed and traces; the same traces are a duplicate)
    st.add(dataclasses.replace(verify_submission(generator), digest="2" * 64))
    label = "generator, observation=relative, reward=rate"
    assert [s.training for s in st.submissions()] == ["split", label]
    rows = build_rows(st.episodes(), None, n_boot=20)
    assert sorted(r.training for r in rows if r.competitor == "Mine") == [label, "split"]
    assert {r.training for r in rows if r.competitor != "Mine"} <= {None}
    assert "| training |" in render(rows, "markdown") and label in render(rows, "markdown")
    short = next(n for n in json.loads(render(rows, "json"))["notes"] if n.startswith("Rows over fewer"))
    assert f"Mine 1.0 (smoke, {label}): SA1, SA2" in short and "Mine 1.0 (smoke, split): SA1, SA2" in short
    assert label in render(rows, "csv").splitlines()[0] + render(rows, "csv") and "training" in render(
        rows, "csv"
    )
    assert {r["training"] for r in json.loads(render(rows, "json"))["rows"]} >= {label, "split"}
    page = render(rows, "html")
    assert f"Mine 1.0 ({label})" in page and "<th>training</th>" in page
    with pytest.raises(SubmissionError, match=re.escape(f"training {label}, seed 0) on SA1/test is stored")):
        st.add(dataclasses.replace(verify_submission(generator), digest="1" * 64))


def test_training_labels_are_one_printable_line_of_bounded_length():
    from leaderboard.verify import TRAINING_MAX, training_label

    assert training_label("heuristic", {"env": {"reward": "rate"}}) is None
    assert training_label("learned", {}) == "split"
    assert training_label("learned", {"env": {"b": 1, "a": True, "c": None}}) == "split, a=true, b=1, c=null"
    odd = training_label("learned", {"env": {"note": "two\nlines\x1b[31m"}})
    assert odd == "split, note=two?lines?[31m"
    long = training_label("learned", {"env": {"k": "x" * 500}})
    assert len(long) == TRAINING_MAX and long.endswith("...")


def test_a_store_of_schema_3_gets_each_submissions_training(tmp_path, sub):
    path = tmp_path / "old.sqlite"
    generator = _learned(sub, 0, "a" * 64)
    generator["train_distribution"] = "generator"
    Store(path).add(verify_submission(generator))
    con = sqlite3.connect(path)
    con.execute("ALTER TABLE submissions DROP COLUMN training")
    con.execute("UPDATE meta SET value = '3' WHERE key = 'schema'")
    con.commit()
    con.close()
    st = Store(path)
    before = path.read_bytes()
    # unmigrated: read from the documents, as the migration will store them
    assert [s.training for s in st.submissions()] == ["generator"]
    assert {e["training"] for e in st.episodes()} == {"generator"}
    assert path.read_bytes() == before
    st.add(verify_submission(with_seed(sub, 0)))  # a write migrates
    assert [s.training for s in st.submissions()] == ["generator", None]
