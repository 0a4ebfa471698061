"""The leaderboard store: accepted (verified) submissions in one SQLite file.

Every write is one ``BEGIN IMMEDIATE`` transaction, so a refused, failed or killed
submission leaves the file exactly as it was, and concurrent submitters queue on SQLite's
lock (``BUSY_TIMEOUT_S``) instead of corrupting it. The default file lives in the user's
data directory; ``DCMARL_DB`` or an explicit path overrides it.

The schema is versioned (``meta.schema``): the first write to a file of an older schema
migrates it inside that write's transaction (``MIGRATIONS``); reading never writes.

A write refuses, leaving the file as it was: an exact duplicate (same digest); a submission
whose (competitor, version, budget, seed, scenario, split) is stored already, unless
``replace=True``; a learned one whose checkpoint sha256 for a scenario is stored under the same
competitor with another seed, or (not re-run) whose traces of a split equal those stored under
the same competitor with another seed (distinct seeds come from distinct checkpoints).
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import json
import os
import pathlib
import sqlite3
from collections.abc import Callable, Iterator
from typing import Any

import platformdirs

from drone_charger_marl.errors import SubmissionError
from leaderboard.verify import (
    REPLAYED,
    REQUIRED_METRICS,
    RERUN,
    VERIFICATIONS,
    VerifiedSubmission,
    trace_digest,
    training_label,
)

SCHEMA_VERSION = "4"
BUSY_TIMEOUT_S = 60.0
"""How long a writer waits for another writer's transaction before giving up."""
DB_ENV = "DCMARL_DB"
EPISODE_COLUMNS = (*REQUIRED_METRICS, "stages")
"""Per-episode columns of the episodes table: what verify requires, plus the stage count."""

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS submissions (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    digest TEXT NOT NULL UNIQUE,
    competitor TEXT NOT NULL,
    version TEXT NOT NULL,
    kind TEXT NOT NULL,
    budget TEXT,
    knowledge TEXT,
    seed INTEGER NOT NULL,
    spec TEXT NOT NULL,
    submitted_at TEXT NOT NULL,
    verified INTEGER NOT NULL,
    document TEXT NOT NULL,
    verification TEXT,
    training TEXT
);
CREATE TABLE IF NOT EXISTS episodes (
    submission_id INTEGER NOT NULL REFERENCES submissions (id),
    scenario TEXT NOT NULL,
    split TEXT NOT NULL,
    deployment_id TEXT NOT NULL,
    objective REAL NOT NULL,
    utility REAL NOT NULL,
    total_time REAL NOT NULL,
    flight_time REAL NOT NULL,
    observing_time REAL NOT NULL,
    charging_time REAL NOT NULL,
    waiting_time REAL NOT NULL,
    charging_stops INTEGER NOT NULL,
    success INTEGER NOT NULL,
    stages INTEGER NOT NULL,
    PRIMARY KEY (submission_id, deployment_id)
);
CREATE TABLE IF NOT EXISTS checkpoints (
    submission_id INTEGER NOT NULL REFERENCES submissions (id),
    scenario TEXT NOT NULL,
    sha256 TEXT NOT NULL,
    PRIMARY KEY (submission_id, scenario)
);
CREATE INDEX IF NOT EXISTS checkpoints_by_sha ON checkpoints (sha256);
CREATE TABLE IF NOT EXISTS traces (
    submission_id INTEGER NOT NULL REFERENCES submissions (id),
    scenario TEXT NOT NULL,
    split TEXT NOT NULL,
    digest TEXT NOT NULL,
    PRIMARY KEY (submission_id, scenario, split)
);
CREATE INDEX IF NOT EXISTS traces_by_digest ON traces (digest);
"""
"""``checkpoints``: each submission's ``checkpoints`` field (scenario -> sha256); ``traces``: the
sha256 of each submitted split's traces (``verify.trace_digest``); both feed the distinct-seed
checks. ``submissions.verification`` is one of ``verify.VERIFICATIONS`` (NULL: stored before
schema 3, replayed). ``submissions.training`` is ``verify.training_label`` (NULL for heuristics
and oracles): a board row is one (competitor, version, budget, training)."""


def default_db_path() -> pathlib.Path:
    """``$DCMARL_DB`` if set, else ``leaderboard.sqlite`` in the user's data directory."""
    env = os.environ.get(DB_ENV)
    if env:
        return pathlib.Path(env)
    return pathlib.Path(platformdirs.user_data_dir("drone-charger-marl")) / "leaderboard.sqlite"


@dataclasses.dataclass(frozen=True)
class StoredSubmission:
    id: int
    digest: str
    competitor: str
    version: str
    kind: str
    knowledge: str | None
    """The declared knowledge class; None for a submission stored before SPEC v1.1."""
    budget: str | None
    seed: int
    spec: str
    submitted_at: str
    verified: bool
    verification: str = REPLAYED
    """One of ``verify.VERIFICATIONS``: replayed, or replayed + re-run."""
    training: str | None = None
    """``verify.training_label``: the training distribution and env options; None if not learned."""


def _add_column(con: sqlite3.Connection, table: str, column: str) -> None:
    if column not in {r[1] for r in con.execute(f"PRAGMA table_info({table})")}:
        con.execute(f"ALTER TABLE {table} ADD COLUMN {column} TEXT")


def _backfill_digests(con: sqlite3.Connection) -> None:
    """Fill ``checkpoints`` and ``traces`` from the stored documents (each was verified when
    stored; one that no longer parses is left out)."""
    for sub_id, document in con.execute("SELECT id, document FROM submissions").fetchall():
        try:
            doc = json.loads(document)
            ckpts = doc.get("checkpoints") or {}
            splits = [
                (
                    r["scenario"],
                    r["split"],
                    trace_digest([(e["deployment_id"], e["stages"]) for e in r["episodes"]]),
                )
                for r in doc["results"]
            ]
        except (ValueError, TypeError, KeyError, AttributeError, RecursionError):
            continue
        con.executemany(
            "INSERT OR IGNORE INTO checkpoints VALUES (?, ?, ?)", [(sub_id, k, v) for k, v in ckpts.items()]
        )
        con.executemany("INSERT OR IGNORE INTO traces VALUES (?, ?, ?, ?)", [(sub_id, *t) for t in splits])


def _to_v3(con: sqlite3.Connection) -> None:
    _add_column(con, "submissions", "verification")
    _backfill_digests(con)


def _labels_from_documents(con: sqlite3.Connection) -> dict[int, str | None]:
    """submission id -> ``training_label`` of its stored document (one that no longer parses gets
    the default label)."""
    out = {}
    for sub_id, kind, document in con.execute("SELECT id, kind, document FROM submissions").fetchall():
        try:
            doc = json.loads(document)
            out[sub_id] = training_label(kind, doc if isinstance(doc, dict) else {})
        except (ValueError, TypeError, AttributeError, RecursionError):
            out[sub_id] = training_label(kind, {})
    return out


def _to_v4(con: sqlite3.Connection) -> None:
    """Add ``submissions.training`` and fill it from each stored document."""
    _add_column(con, "submissions", "training")
    con.executemany(
        "UPDATE submissions SET training = ? WHERE id = ?",
        [(label, sub_id) for sub_id, label in _labels_from_documents(con).items()],
    )


MIGRATIONS: dict[str, tuple[str, Callable[[sqlite3.Connection], None]]] = {
    "1": ("2", lambda con: _add_column(con, "submissions", "knowledge")),
    "2": ("3", _to_v3),
    "3": ("4", _to_v4),
}
"""schema -> (next schema, the step). v2 (SPEC v1.1) adds ``submissions.knowledge`` (rows stored
before it keep NULL there: undeclared); v3 adds ``submissions.verification`` (NULL: replayed) and
fills the ``checkpoints`` and ``traces`` tables from the stored documents; v4 adds
``submissions.training`` (``verify.training_label`` of each stored document)."""


def _migrate(con: sqlite3.Connection) -> None:
    """Bring a store of an older schema up to ``SCHEMA_VERSION`` (inside the caller's transaction)."""
    con.execute("INSERT OR IGNORE INTO meta VALUES ('schema', ?)", (SCHEMA_VERSION,))
    (version,) = con.execute("SELECT value FROM meta WHERE key = 'schema'").fetchone()
    while version != SCHEMA_VERSION:
        if version not in MIGRATIONS:
            raise SubmissionError(
                f"leaderboard store schema ({version!r}) is not one this package knows (it writes "
                f"{SCHEMA_VERSION!r}); use the drone-charger-marl release that wrote it."
            )
        version, step = MIGRATIONS[version]
        step(con)
        con.execute("UPDATE meta SET value = ? WHERE key = 'schema'", (version,))


def _knowledge_column(con: sqlite3.Connection, alias: str = "") -> str:
    """``knowledge``, or NULL for a store of schema 1 not yet migrated (reads do not migrate)."""
    cols = {r[1] for r in con.execute("PRAGMA table_info(submissions)")}
    return f"{alias}knowledge" if "knowledge" in cols else "NULL AS knowledge"


def _verification_column(con: sqlite3.Connection, alias: str = "") -> str:
    """``verification`` (NULL read as ``REPLAYED``), also for a store of schema < 3 not yet migrated."""
    cols = {r[1] for r in con.execute("PRAGMA table_info(submissions)")}
    column = f"{alias}verification" if "verification" in cols else "NULL"
    return f"COALESCE({column}, '{REPLAYED}') AS verification"


def _stored_labels(con: sqlite3.Connection) -> dict[int, str | None] | None:
    """None when ``submissions.training`` exists; for a store of schema < 4 not yet migrated (reads
    do not migrate), the labels its migration would store."""
    cols = {r[1] for r in con.execute("PRAGMA table_info(submissions)")}
    return None if "training" in cols else _labels_from_documents(con)


def _training_column(labels: dict[int, str | None] | None, alias: str = "") -> str:
    return f"{alias}training" if labels is None else "NULL AS training"


def _refuse_duplicate(con: sqlite3.Connection, digest: str) -> None:
    try:
        row = con.execute(
            "SELECT id, competitor, version, seed, submitted_at FROM submissions WHERE digest = ?", (digest,)
        ).fetchone()
    except sqlite3.OperationalError as e:  # a store without the table yet (read-only check)
        if "no such table" in str(e):
            return
        raise
    if row is not None:
        raise SubmissionError(
            f"exact duplicate of stored submission #{row[0]} ({row[1]} {row[2]}, seed {row[3]}, "
            f"submitted {row[4]}); nothing stored."
        )


def _who(competitor: str, version: str, budget: str | None, seed: int, training: str | None = None) -> str:
    trained = f", training {training}" if training is not None else ""
    return f"{competitor} {version} (budget {budget or '-'}{trained}, seed {seed})"


def _refuse_same_key(con: sqlite3.Connection, v: VerifiedSubmission) -> None:
    """A later submission never silently replaces an earlier one: refuse a stored cell key
    (competitor, version, budget, training, seed, scenario, split)."""
    stored = con.execute(
        "SELECT s.id, s.submitted_at, e.scenario, e.split FROM submissions s JOIN episodes e "
        "ON e.submission_id = s.id WHERE s.competitor = ? AND s.version = ? AND s.budget IS ? AND s.seed = ? "
        "AND s.training IS ? GROUP BY s.id, e.scenario, e.split ORDER BY s.id",
        (v.competitor, v.version, v.budget, v.seed, v.training),
    ).fetchall()
    mine = {(s, p) for s, p, _ in v.trace_digests}
    for sub_id, when, scenario, split in stored:
        if (scenario, split) in mine:
            raise SubmissionError(
                f"{_who(v.competitor, v.version, v.budget, v.seed, v.training)} on {scenario}/{split} is stored already "
                f"(#{sub_id}, submitted {when}); a later submission never silently replaces an earlier one: "
                "nothing stored (the store's owner replaces it with `dcmarl submit --replace`)."
            )


def _refuse_reused_checkpoint(con: sqlite3.Connection, v: VerifiedSubmission) -> None:
    """Distinct seeds come from distinct checkpoints: a scenario's checkpoint sha256 stored under
    the same competitor (any version or budget) with another seed is refused."""
    for scenario, sha in sorted(v.checkpoints.items()):
        row = con.execute(
            "SELECT s.id, s.version, s.budget, s.seed FROM checkpoints c JOIN submissions s ON s.id = c.submission_id "
            "WHERE c.sha256 = ? AND c.scenario = ? AND s.competitor = ? AND s.kind = 'learned' AND s.seed != ? "
            "ORDER BY s.id LIMIT 1",
            (sha, scenario, v.competitor, v.seed),
        ).fetchone()
        if row is not None:
            raise SubmissionError(
                f"the {scenario} checkpoint (sha256 {sha[:12]}...) is stored already as "
                f"{_who(v.competitor, row[1], row[2], row[3])} (#{row[0]}); distinct seeds must come from "
                f"distinct checkpoints: nothing stored as seed {v.seed}."
            )


def _refuse_repeated_traces(con: sqlite3.Connection, v: VerifiedSubmission) -> None:
    """A learned submission that was not re-run: traces of a split identical to those stored
    under the same competitor with another seed show one checkpoint submitted as two seeds."""
    for scenario, split, digest in v.trace_digests:
        row = con.execute(
            "SELECT s.id, s.version, s.budget, s.seed FROM traces t JOIN submissions s ON s.id = t.submission_id "
            "WHERE t.digest = ? AND t.scenario = ? AND t.split = ? AND s.competitor = ? AND s.seed != ? "
            "ORDER BY s.id LIMIT 1",
            (digest, scenario, split, v.competitor, v.seed),
        ).fetchone()
        if row is not None:
            raise SubmissionError(
                f"the {scenario}/{split} traces are identical to those stored as "
                f"{_who(v.competitor, row[1], row[2], row[3])} (#{row[0]}); distinct seeds must come from "
                f"distinct checkpoints: nothing stored as seed {v.seed} (a registered learned competitor "
                "re-run with `dcmarl submit --checkpoints DIR` may repeat traces)."
            )


def _episode_rows(sub_id: int, verified: VerifiedSubmission) -> Iterator[tuple[Any, ...]]:
    for e in verified.episodes:
        m = e.metrics
        yield (sub_id, e.scenario, e.split, e.deployment_id, *(m[c] for c in EPISODE_COLUMNS))


class Store:
    """One SQLite leaderboard file. Cheap to create; each call opens its own connection."""

    def __init__(self, path: str | os.PathLike[str] | None = None) -> None:
        self.path = pathlib.Path(path) if path is not None else default_db_path()

    @contextlib.contextmanager
    def _connect(self, write: bool) -> Iterator[sqlite3.Connection]:
        if write:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        elif not self.path.exists():
            raise SubmissionError(
                f"leaderboard store ({str(self.path)!r}) does not exist; submit something first."
            )
        try:
            con = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None)
        except sqlite3.Error as e:
            raise SubmissionError(f"leaderboard store ({str(self.path)!r}) cannot be opened: {e}.") from None
        try:
            con.execute(f"PRAGMA busy_timeout = {int(BUSY_TIMEOUT_S * 1000)}")
            con.execute("PRAGMA foreign_keys = ON")
            yield con
        except sqlite3.Error as e:  # e.g. a file that is not an SQLite database: one line, not a traceback
            detail = " ".join(str(e).split())
            raise SubmissionError(f"leaderboard store ({str(self.path)!r}): {detail}.") from None
        finally:
            con.close()

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        """``BEGIN IMMEDIATE`` ... ``COMMIT``; any exception rolls everything back."""
        with self._connect(write=True) as con:
            con.execute("BEGIN IMMEDIATE")
            try:
                # executescript() would COMMIT first; run the schema statements one by one.
                for statement in _SCHEMA.split(";"):
                    if statement.strip():
                        con.execute(statement)
                _migrate(con)
                yield con
            except BaseException:
                con.execute("ROLLBACK")
                raise
            con.execute("COMMIT")

    def add(
        self, verified: VerifiedSubmission, *, submitted_at: str | None = None, replace: bool = False
    ) -> int:
        """Store a verified submission in one transaction; its id.

        Refuses (``SubmissionError``, nothing written): an exact duplicate; a (competitor, version,
        budget, seed, scenario, split) stored already unless ``replace`` (then the new one counts,
        the old one stays in the history); for a learned competitor, a scenario's checkpoint
        sha256, or (when not re-run) a split's traces, stored under the same competitor with
        another seed.
        """
        if verified.verification not in VERIFICATIONS:
            raise SubmissionError(
                f"verification ({verified.verification!r}) must be one of {list(VERIFICATIONS)}."
            )
        when = submitted_at or datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        document = json.dumps(verified.document, allow_nan=False)
        with self._transaction() as con:
            _refuse_duplicate(con, verified.digest)
            if not replace:
                _refuse_same_key(con, verified)
            if verified.kind == "learned":
                _refuse_reused_checkpoint(con, verified)
                if verified.verification != RERUN:
                    _refuse_repeated_traces(con, verified)
            cur = con.execute(
                "INSERT INTO submissions (digest, competitor, version, kind, knowledge, budget, seed, spec, "
                "submitted_at, verified, document, verification, training) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, 1, ?, ?, ?)",
                (
                    verified.digest,
                    verified.competitor,
                    verified.version,
                    verified.kind,
                    verified.knowledge,
                    verified.budget,
                    verified.seed,
                    verified.spec,
                    when,
                    document,
                    verified.verification,
                    verified.training,
                ),
            )
            sub_id = int(cur.lastrowid)
            placeholders = ", ".join("?" * (4 + len(EPISODE_COLUMNS)))
            con.executemany(
                f"INSERT INTO episodes (submission_id, scenario, split, deployment_id, {', '.join(EPISODE_COLUMNS)}) "
                f"VALUES ({placeholders})",
                _episode_rows(sub_id, verified),
            )
            con.executemany(
                "INSERT INTO checkpoints VALUES (?, ?, ?)",
                [(sub_id, k, v) for k, v in sorted(verified.checkpoints.items())],
            )
            con.executemany(
                "INSERT INTO traces VALUES (?, ?, ?, ?)", [(sub_id, *t) for t in verified.trace_digests]
            )
        return sub_id

    def refuse_duplicate(self, digest: str) -> None:
        """Raise the exact-duplicate refusal if a submission of ``digest`` is stored (a caller
        checks this before the costly re-run; ``add`` checks it again in its transaction)."""
        if self.path.exists():
            with self._connect(write=False) as con:
                _refuse_duplicate(con, digest)

    def has_digest(self, digest: str) -> bool:
        if not self.path.exists():
            return False
        with self._connect(write=False) as con:
            return con.execute("SELECT 1 FROM submissions WHERE digest = ?", (digest,)).fetchone() is not None

    def submissions(self) -> list[StoredSubmission]:
        """Every stored submission, oldest first."""
        if not self.path.exists():
            return []
        with self._connect(write=False) as con:
            labels = _stored_labels(con)
            rows = con.execute(
                f"SELECT id, digest, competitor, version, kind, {_knowledge_column(con)}, budget, seed, spec, "
                f"submitted_at, verified, {_verification_column(con)}, {_training_column(labels)} "
                "FROM submissions ORDER BY id"
            ).fetchall()
        return [
            StoredSubmission(*r[:10], bool(r[10]), r[11], r[12] if labels is None else labels[r[0]])
            for r in rows
        ]

    def episodes(self, split: str = "test") -> list[dict[str, Any]]:
        """Every stored episode of ``split`` with its submission's header, oldest first."""
        if not self.path.exists():
            return []
        cols = ", ".join(f"e.{c}" for c in EPISODE_COLUMNS)
        with self._connect(write=False) as con:
            labels = _stored_labels(con)
            con.row_factory = sqlite3.Row
            rows = con.execute(
                f"SELECT s.id AS submission_id, s.competitor, s.version, s.kind, {_knowledge_column(con, 's.')}, "
                f"s.budget, s.seed, s.submitted_at, {_verification_column(con, 's.')}, {_training_column(labels, 's.')}, "
                f"s.verified, e.scenario, e.split, e.deployment_id, {cols} FROM episodes e "
                "JOIN submissions s ON s.id = e.submission_id WHERE e.split = ? ORDER BY s.id, e.deployment_id",
                (split,),
            ).fetchall()
        out = [dict(r) for r in rows]
        if labels is not None:
            for e in out:
                e["training"] = labels[e["submission_id"]]
        return out

    def document(self, submission_id: int) -> dict[str, Any]:
        """The submission as it was received."""
        with self._connect(write=False) as con:
            row = con.execute("SELECT document FROM submissions WHERE id = ?", (submission_id,)).fetchone()
        if row is None:
            raise SubmissionError(f"submission id ({submission_id}) is not in the store {str(self.path)!r}.")
        try:
            return json.loads(row[0])
        except (ValueError, TypeError, RecursionError) as e:
            raise SubmissionError(
                f"leaderboard store ({str(self.path)!r}): submission #{submission_id} holds no valid JSON "
                f"({type(e).__name__})."
            ) from None

    def snapshot(self) -> tuple[tuple[Any, ...], ...]:
        """Every row of every table, in order: equal snapshots mean an unchanged store."""
        if not self.path.exists():
            return ()
        with self._connect(write=False) as con:
            out: list[tuple[Any, ...]] = []
            for table in ("meta", "submissions", "episodes", "checkpoints", "traces"):
                try:
                    out.extend((table, *r) for r in con.execute(f"SELECT * FROM {table} ORDER BY 1, 2"))
                except sqlite3.OperationalError:  # table not created yet
                    continue
            return tuple(out)
