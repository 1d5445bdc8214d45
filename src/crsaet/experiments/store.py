"""The results database: SQLite (stdlib), one row per run, committed as each run finishes.

A row is keyed by (study, scenario hash, method label, method hash, seed, code version), so
an interrupted study resumes by skipping what is finished and never loses a finished run.
A run that raised is stored as ``failed`` with its traceback, and is tried again on the next
invocation.
"""

from __future__ import annotations

import io
import json
import sqlite3
import time
from collections.abc import Iterator
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.errors import StoreError
from crsaet.outputs import dumps

SCHEMA_NAME = "crsaet-results"
SCHEMA_VERSION = "1"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    study TEXT NOT NULL,
    scenario TEXT NOT NULL,
    scenario_hash TEXT NOT NULL,
    method TEXT NOT NULL,
    method_hash TEXT NOT NULL,
    seed INTEGER NOT NULL,
    version TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    result TEXT,
    traceback TEXT,
    finished REAL NOT NULL,
    PRIMARY KEY (study, scenario_hash, method, method_hash, seed, version)
);
CREATE TABLE IF NOT EXISTS trajectories (
    study TEXT NOT NULL,
    scenario_hash TEXT NOT NULL,
    method TEXT NOT NULL,
    method_hash TEXT NOT NULL,
    seed INTEGER NOT NULL,
    version TEXT NOT NULL,
    npz BLOB NOT NULL,
    PRIMARY KEY (study, scenario_hash, method, method_hash, seed, version)
);
"""
"""``trajectories`` holds the recorded arrays of the runs a report draws (a compressed
``.npz``, :mod:`crsaet.sim.recorder`); databases from before it simply have none."""


@dataclass(frozen=True)
class RunKey:
    """Identity of one run in the store."""

    study: str
    scenario: str
    scenario_hash: str
    method: str
    method_hash: str
    seed: int
    version: str


class ResultStore:
    """A results database file.

    Example:
        >>> import tempfile, os
        >>> path = os.path.join(tempfile.mkdtemp(), "r.sqlite")
        >>> store = ResultStore(path)
        >>> key = RunKey("s", "scenario1", "h", "sweep", "m", 0, "0.1.0")
        >>> store.put_ok(key, {"steps": 3})
        >>> store.is_done(key)
        True
    """

    def __init__(self, path: str | Path, *, readonly: bool = False) -> None:
        self.path = Path(path)
        self.readonly = readonly
        if self.path.exists() and self.path.is_dir():
            raise StoreError(f"--db {self.path}: is a folder; give a file path")
        try:
            if readonly:
                uri = f"{self.path.resolve().as_uri()}?mode=ro"
                self._conn = sqlite3.connect(uri, uri=True, timeout=30.0)
            else:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._conn = sqlite3.connect(self.path, timeout=30.0)
            self._check_or_init()
        except sqlite3.OperationalError as exc:
            raise StoreError(
                f"--db {self.path}: cannot open the results database ({exc}); give a "
                "writable file path"
            ) from None
        except sqlite3.DatabaseError as exc:
            raise StoreError(
                f"--db {self.path}: not a crs-aet results database ({exc}); give another "
                "--db path or move this file away"
            ) from None
        except OSError as exc:
            raise StoreError(
                f"--db {self.path}: cannot create the results database ({exc.strerror}); "
                "give a writable file path"
            ) from None

    def check_writable(self) -> None:
        """Prove that a finished run could be stored, before any run starts.

        A write is tried inside a transaction that is rolled back, so a read-only file, a
        read-only folder (SQLite needs its journal beside the file) or a read-only file
        system is refused up front instead of losing the first finished mission.
        """
        try:
            self._conn.execute("BEGIN IMMEDIATE")
            try:
                self._conn.execute("CREATE TABLE write_probe (x INTEGER)")
            finally:
                self._conn.execute("ROLLBACK")
        except sqlite3.OperationalError as exc:
            raise StoreError(
                f"--db {self.path}: the results database is not writable ({exc}); give a "
                "writable --db path, or copy the file somewhere writable"
            ) from None

    def _check_or_init(self) -> None:
        c = self._conn
        tables = {r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if not tables and self.readonly:
            raise StoreError(f"--db {self.path}: an empty file, not a crs-aet results database")
        if tables and "meta" not in tables:
            raise StoreError(
                f"{self.path}: this SQLite file belongs to something else (tables: "
                f"{', '.join(sorted(tables))}); give another --db path"
            )
        if "meta" in tables:
            meta = dict(c.execute("SELECT key, value FROM meta").fetchall())
            if meta.get("schema") != SCHEMA_NAME:
                raise StoreError(
                    f"{self.path}: not a crs-aet results database; give another --db path"
                )
            if meta.get("schema_version") != SCHEMA_VERSION:
                raise StoreError(
                    f"{self.path}: results schema {meta.get('schema_version')} is not "
                    f"{SCHEMA_VERSION}; use a new --db file"
                )
            if not self.readonly and "trajectories" not in tables:
                with c:
                    c.executescript(_SCHEMA)  # a database from before the table
            return
        with c:
            c.executescript(_SCHEMA)
            c.executemany(
                "INSERT INTO meta VALUES (?, ?)",
                [("schema", SCHEMA_NAME), ("schema_version", SCHEMA_VERSION)],
            )

    def close(self) -> None:
        self._conn.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ writes
    def _put(
        self,
        key: RunKey,
        status: str,
        result: str | None,
        tb: str | None,
        trajectory: bytes | None = None,
    ) -> None:
        try:
            self._insert(key, status, result, tb, trajectory)
        except sqlite3.OperationalError as exc:
            raise StoreError(
                f"--db {self.path}: could not store the run {key.method} seed {key.seed} "
                f"({exc}); every run stored before it is kept, and rerunning the same "
                "command resumes once the database is writable"
            ) from None

    def _insert(
        self,
        key: RunKey,
        status: str,
        result: str | None,
        tb: str | None,
        trajectory: bytes | None,
    ) -> None:
        # one transaction: a run is never stored without the arrays it recorded (a stop
        # between two commits would leave it done, so never rerun, and without its panels)
        with self._conn:
            self._conn.execute(
                "INSERT OR REPLACE INTO runs VALUES (?,?,?,?,?,?,?,?,?,?,?)",
                (
                    key.study,
                    key.scenario,
                    key.scenario_hash,
                    key.method,
                    key.method_hash,
                    key.seed,
                    key.version,
                    status,
                    result,
                    tb,
                    time.time(),
                ),
            )
            if trajectory is not None:
                self._conn.execute(
                    "INSERT OR REPLACE INTO trajectories VALUES (?,?,?,?,?,?,?)",
                    (*_key_values(key), trajectory),
                )

    def put_ok(self, key: RunKey, result: dict[str, Any], trajectory: bytes | None = None) -> None:
        """Store a finished run with its recorded arrays if any (``trajectory``: a
        compressed ``.npz``, see :func:`pack_arrays`), committed at once and together."""
        self._put(key, "ok", dumps(result), None, trajectory)

    def put_failed(self, key: RunKey, traceback: str) -> None:
        """Store a run that raised, with its traceback."""
        self._put(key, "failed", None, traceback)

    # ------------------------------------------------------------------ reads
    def is_done(self, key: RunKey) -> bool:
        row = self._conn.execute(
            "SELECT status FROM runs WHERE study=? AND scenario_hash=? AND method=? AND "
            "method_hash=? AND seed=? AND version=?",
            (key.study, key.scenario_hash, key.method, key.method_hash, key.seed, key.version),
        ).fetchone()
        return row is not None and row[0] == "ok"

    def get(self, key: RunKey) -> dict[str, Any] | None:
        """The stored result of a finished run, or None."""
        row = self._conn.execute(
            "SELECT result FROM runs WHERE study=? AND scenario_hash=? AND method=? AND "
            "method_hash=? AND seed=? AND version=? AND status='ok'",
            (key.study, key.scenario_hash, key.method, key.method_hash, key.seed, key.version),
        ).fetchone()
        return json.loads(row[0]) if row is not None and row[0] else None

    def trajectory(self, key: RunKey) -> dict[str, NDArray[np.generic]] | None:
        """The recorded arrays of a stored run, or None (not recorded, or an older database)."""
        if not self._has_trajectories():
            return None
        row = self._conn.execute(
            "SELECT npz FROM trajectories WHERE study=? AND scenario_hash=? AND method=? AND "
            "method_hash=? AND seed=? AND version=?",
            _key_values(key),
        ).fetchone()
        return None if row is None else unpack_arrays(row[0])

    def _has_trajectories(self) -> bool:
        return (
            self._conn.execute(
                "SELECT 1 FROM sqlite_master WHERE type='table' AND name='trajectories'"
            ).fetchone()
            is not None
        )

    def rows(self, study: str | None = None, status: str = "ok") -> Iterator[dict[str, Any]]:
        """Stored runs as dicts (``result`` decoded), in insertion order."""
        q = (
            "SELECT study, scenario, scenario_hash, method, method_hash, seed, version, status,"
            " result, traceback FROM runs"
        )
        q += " WHERE status=?" + (" AND study=?" if study else "") + " ORDER BY rowid"
        args: tuple[Any, ...] = (status, study) if study else (status,)
        names = (
            "study",
            "scenario",
            "scenario_hash",
            "method",
            "method_hash",
            "seed",
            "version",
            "status",
            "result",
            "traceback",
        )
        with closing(self._conn.execute(q, args)) as cur:
            for row in cur:
                out = dict(zip(names, row, strict=True))
                out["result"] = json.loads(out["result"]) if out["result"] else None
                yield out

    def studies(self) -> list[str]:
        return [r[0] for r in self._conn.execute("SELECT DISTINCT study FROM runs ORDER BY study")]

    def count(self, status: str = "ok") -> int:
        return int(
            self._conn.execute("SELECT COUNT(*) FROM runs WHERE status=?", (status,)).fetchone()[0]
        )


def _key_values(key: RunKey) -> tuple[str, str, str, str, int, str]:
    return (key.study, key.scenario_hash, key.method, key.method_hash, key.seed, key.version)


def pack_arrays(arrays: dict[str, NDArray[np.generic]]) -> bytes:
    """Arrays as the bytes of a compressed ``.npz`` (what :meth:`ResultStore.put_ok` stores)."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def unpack_arrays(blob: bytes) -> dict[str, NDArray[np.generic]]:
    """The inverse of :func:`pack_arrays`."""
    with np.load(io.BytesIO(blob)) as data:
        return {k: data[k] for k in data.files}
