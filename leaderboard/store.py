"""The leaderboard store: accepted (verified) submissions in one SQLite file.

Every write is one ``BEGIN IMMEDIATE`` transaction, so a refused, failed or killed
submission leaves the file exactly as it was, and concurrent submitters queue on SQLite's
lock (``BUSY_TIMEOUT_S``) instead of corrupting it. The default file lives in the user's
data directory; ``DCMARL_DB`` or an explicit path overrides it.

The schema is versioned (``meta.schema``): the first write to a file of an older schema
migrates it inside that write's transaction (``MIGRATIONS``); reading never writes.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import json
import os
import pathlib
import sqlite3
from collections.abc import Iterator
from typing import Any

import platformdirs

from drone_charger_marl.errors import SubmissionError
from leaderboard.verify import REQUIRED_METRICS, VerifiedSubmission

SCHEMA_VERSION = "2"
MIGRATIONS: dict[str, tuple[str, tuple[str, ...]]] = {
    "1": ("2", ("ALTER TABLE submissions ADD COLUMN knowledge TEXT",)),
}
"""schema -> (next schema, its statements). v2 (SPEC v1.1) adds ``submissions.knowledge``;
rows stored before it keep NULL there (undeclared)."""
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
    document TEXT NOT NULL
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
"""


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
        version, statements = MIGRATIONS[version]
        for statement in statements:
            con.execute(statement)
        con.execute("UPDATE meta SET value = ? WHERE key = 'schema'", (version,))


def _knowledge_column(con: sqlite3.Connection, alias: str = "") -> str:
    """``knowledge``, or NULL for a store of schema 1 not yet migrated (reads do not migrate)."""
    cols = {r[1] for r in con.execute("PRAGMA table_info(submissions)")}
    return f"{alias}knowledge" if "knowledge" in cols else "NULL AS knowledge"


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

    def add(self, verified: VerifiedSubmission, *, submitted_at: str | None = None) -> int:
        """Store a verified submission in one transaction; its id. Refuses exact duplicates."""
        when = submitted_at or datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        document = json.dumps(verified.document, allow_nan=False)
        with self._transaction() as con:
            row = con.execute(
                "SELECT id, competitor, version, seed, submitted_at FROM submissions WHERE digest = ?",
                (verified.digest,),
            ).fetchone()
            if row is not None:
                raise SubmissionError(
                    f"exact duplicate of stored submission #{row[0]} ({row[1]} {row[2]}, seed {row[3]}, "
                    f"submitted {row[4]}); nothing stored."
                )
            cur = con.execute(
                "INSERT INTO submissions (digest, competitor, version, kind, knowledge, budget, seed, spec, "
                "submitted_at, verified, document) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, 1, ?)",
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
                ),
            )
            sub_id = int(cur.lastrowid)
            placeholders = ", ".join("?" * (4 + len(EPISODE_COLUMNS)))
            con.executemany(
                f"INSERT INTO episodes (submission_id, scenario, split, deployment_id, {', '.join(EPISODE_COLUMNS)}) "
                f"VALUES ({placeholders})",
                _episode_rows(sub_id, verified),
            )
        return sub_id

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
            rows = con.execute(
                f"SELECT id, digest, competitor, version, kind, {_knowledge_column(con)}, budget, seed, spec, "
                "submitted_at, verified FROM submissions ORDER BY id"
            ).fetchall()
        return [StoredSubmission(*r[:10], bool(r[10])) for r in rows]

    def episodes(self, split: str = "test") -> list[dict[str, Any]]:
        """Every stored episode of ``split`` with its submission's header, oldest first."""
        if not self.path.exists():
            return []
        cols = ", ".join(f"e.{c}" for c in EPISODE_COLUMNS)
        with self._connect(write=False) as con:
            con.row_factory = sqlite3.Row
            rows = con.execute(
                f"SELECT s.id AS submission_id, s.competitor, s.version, s.kind, {_knowledge_column(con, 's.')}, "
                "s.budget, s.seed, s.submitted_at, "
                f"s.verified, e.scenario, e.split, e.deployment_id, {cols} FROM episodes e "
                "JOIN submissions s ON s.id = e.submission_id WHERE e.split = ? ORDER BY s.id, e.deployment_id",
                (split,),
            ).fetchall()
        return [dict(r) for r in rows]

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
            for table in ("meta", "submissions", "episodes"):
                try:
                    out.extend((table, *r) for r in con.execute(f"SELECT * FROM {table} ORDER BY 1, 2"))
                except sqlite3.OperationalError:  # table not created yet
                    continue
            return tuple(out)
