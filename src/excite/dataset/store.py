"""Crash-safe storage of solved instances: one SQLite file, one transaction per instance.

SQLite (stdlib) in WAL mode commits each finished instance atomically, so killing the writer at
any moment loses at most the instances still being solved. A ``meta`` table holds the
:class:`~excite.dataset.settings.DatasetSettings` that produced the data; opening a store with
other settings is refused, which is what makes resuming safe.

Format version 3 added a ``torque_ratio`` column (max |tau| / tau_max of each design on the dense
grid with the worst-case payload; NULL where torques were not checked), version 4 a
``min_clearance`` column (m: the least distance between the bodies kept apart on the dense grid;
NULL where collisions were not checked), version 5 a ``regressor_cond`` column (cond(Y_L) of the
plain regressor whatever the criterion: above ``excite.excitation.solver.POOR_CONDITION`` a design
hardly excites some payload parameters). Stores of versions 2 to 4 (made before them) are read,
and resumed, in their own layout, the missing columns as NaN.
"""

from __future__ import annotations

import json
import os
import sqlite3
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

from excite._files import atomic_output, refuse_inputs, refuse_other_format, require_file
from excite._json import dumps, finite
from excite.dataset.settings import DatasetSettings
from excite.exceptions import StoreError
from excite.robot.model import robot_mismatch

Array = NDArray[np.float64]
FORMAT = "excite-dataset"
FORMAT_VERSION = 5
SUFFIXES = (".sqlite", ".sqlite3", ".db")  # a new store's name ends in one, or in none known
READABLE_VERSIONS = (2, 3, 4, 5)  # 2: no torque_ratio, 3: no min_clearance, 4: no regressor_cond
OPTIONAL_RESULTS = ("torque_ratio", "min_clearance", "regressor_cond")  # added by versions 3-5


SHOWN_DIFFERENCES = 6  # settings named in the error of a resume with other settings


def _differences(key: str, was: Any, now: Any) -> list[tuple[str, Any, Any]]:
    """The leaves (dotted key, stored value, this run's) where two JSON values differ: nested
    settings are compared key by key, so an error names ``limits.ddq_max``, not all limits."""
    if isinstance(was, dict) and isinstance(now, dict):
        return [
            entry
            for k in sorted(set(was) | set(now))
            for entry in _differences(f"{key}.{k}", was.get(k), now.get(k))
        ]
    return [] if was == now else [(key, was, now)]


@dataclass(frozen=True)
class Columns:
    """Column layout of the instances table for n joints and P amplitude pairs."""

    n_joints: int
    amplitude_names: tuple[str, ...]
    version: int = FORMAT_VERSION

    @property
    def q0(self) -> tuple[str, ...]:
        return tuple(f"q0_{i + 1}" for i in range(self.n_joints))

    @property
    def results(self) -> tuple[str, ...]:
        """The per-instance numbers after q0 and the amplitudes."""
        extra = OPTIONAL_RESULTS[: max(0, self.version - 2)]
        return ("f", "cond", "sigma_min", "iterations", "time_s", *extra)

    @property
    def numeric(self) -> tuple[str, ...]:
        return (*self.q0, *self.amplitude_names, *self.results)

    @property
    def all(self) -> tuple[str, ...]:
        return ("idx", *self.numeric, "status", "worker")


class DatasetStore:
    """An open data-set file. Use :meth:`create_or_resume` to write, :meth:`open` to read."""

    def __init__(self, path: Path, connection: sqlite3.Connection, meta: dict[str, Any]) -> None:
        self.path = path
        self._db = connection
        self.meta = meta
        self.settings = DatasetSettings.from_meta(meta)
        self._lock_handle: BinaryIO | None = None
        self.columns = Columns(
            self.settings.n_joints, self.settings.amplitude_columns, int(meta["format_version"])
        )

    @staticmethod
    def _reopenable_immutable(path: Path) -> bool:
        """A read-only open failed (SQLite could not create its shared-memory file: a full or
        read-only disk). Reading the file as immutable is exact when no write-ahead log holds
        rows that are not in the file yet."""
        wal = path.with_name(path.name + "-wal")
        return not wal.exists() or wal.stat().st_size == 0

    @staticmethod
    def _connect(path: Path, writable: bool = True, immutable: bool = False) -> sqlite3.Connection:
        """A connection; read-only (and without touching the file) unless ``writable``."""
        try:
            if writable:
                return sqlite3.connect(str(path), timeout=30.0)
            mutable = os.access(path, os.W_OK) and os.access(path.parent, os.W_OK)
            mutable = mutable and not immutable
            uri = f"{path.resolve().as_uri()}?mode=ro" + ("" if mutable else "&immutable=1")
            return sqlite3.connect(uri, uri=True, timeout=30.0)
        except sqlite3.DatabaseError as err:
            raise StoreError(f"{path} is not a readable data-set file: {err}") from err

    @staticmethod
    def _check_integrity(db: sqlite3.Connection, path: Path) -> None:
        """SQLite's quick check, then the instances table's shape: a damaged file is refused
        before anything reads or writes it."""
        try:
            problems = [r[0] for r in db.execute("PRAGMA quick_check").fetchall()]
        except sqlite3.DatabaseError as err:
            raise StoreError(f"{path} is not a readable data-set file: {err}") from err
        if problems != ["ok"]:
            first = " ".join(" ".join(problems).replace("*** in database main ***", "").split())
            raise StoreError(
                f"{path} is damaged ({first[:120]}); it is neither read nor written: regenerate "
                "it or restore a copy"
            )

    @staticmethod
    def _enable_wal(db: sqlite3.Connection) -> None:
        """WAL journaling: each committed instance survives a crash; set only on our own files."""
        db.execute("PRAGMA journal_mode=WAL")
        db.execute("PRAGMA synchronous=NORMAL")

    @classmethod
    def open(cls, path: str | Path, writable: bool = False) -> DatasetStore:
        """Open an existing data set: read-only (a read-only file or folder is fine), or for
        appending with ``writable`` (one writer at a time: see :meth:`create_or_resume`)."""
        p = require_file(path, "data-set file", StoreError)
        db = cls._connect(p, writable)
        try:
            cls._check_integrity(db, p)
        except StoreError:
            db.close()
            if writable or not cls._reopenable_immutable(p):
                raise
            db = cls._connect(p, writable, immutable=True)  # a full disk: read it in place
            cls._check_integrity(db, p)
        try:
            rows = db.execute("SELECT key, value FROM meta").fetchall()
        except sqlite3.DatabaseError as err:
            db.close()
            raise StoreError(f"{p} is not an excite data set (no meta table): {err}") from err
        try:
            meta = {k: json.loads(v) for k, v in rows}
        except (TypeError, json.JSONDecodeError) as err:
            db.close()
            raise StoreError(f"{p} is not an excite data set (unreadable meta table)") from err
        if meta.get("format") != FORMAT:
            db.close()
            raise StoreError(f"{p} is not an excite data set")
        if meta.get("format_version") not in READABLE_VERSIONS:
            db.close()
            raise StoreError(
                f"{p} was made by another version of excite (data-set format version "
                f"{meta.get('format_version')}); this excite reads versions "
                f"{', '.join(map(str, READABLE_VERSIONS))}"
            )
        if writable:
            cls._enable_wal(db)
        try:
            store = cls(p, db, meta)
            store._check_schema()
            return store
        except StoreError as err:
            db.close()
            raise StoreError(f"{p}: {err}") from err

    def _check_schema(self) -> None:
        """The instances table has exactly the columns of the settings, idx as primary key."""
        info = self._db.execute("PRAGMA table_info(instances)").fetchall()
        names = tuple(r[1] for r in info)
        if names != self.columns.all or not any(r[1] == "idx" and r[5] == 1 for r in info):
            missing = sorted(set(self.columns.all) - set(names))
            raise StoreError(
                "the instances table does not match the settings"
                + (f" (missing columns {missing})" if missing else "")
            )

    def _lock(self) -> None:
        """Become the one writer of this file (an advisory lock held until :meth:`close`);
        StoreError naming the holder if another process writes it."""
        import fcntl
        import socket

        handle = self.path.open("rb")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as err:
            handle.close()
            holder = self.meta.get("writer") or {}
            raise StoreError(
                f"{self.path} is being written by another excite process (pid "
                f"{holder.get('pid', '?')} on {holder.get('host', '?')}); wait for it to finish "
                "or use another file"
            ) from err
        self._lock_handle = handle
        self.set_meta("writer", {"host": socket.gethostname(), "pid": os.getpid()})

    @classmethod
    def create_or_resume(
        cls, path: str | Path, settings: DatasetSettings, n_requested: int
    ) -> DatasetStore:
        """Create the file for ``settings``, or reopen it if it was made with the same settings
        (and, for a sampler whose points depend on the count, the same ``n_requested``)."""
        from excite import __version__

        meta = {
            **settings.to_meta(),
            "n_requested": int(n_requested),
            "excite_version": __version__,
        }
        p = Path(path)
        if p.exists():
            store = cls.open(p, writable=True)
            try:
                store.check_settings(settings, n_requested)
                store._lock()
            except StoreError:
                store.close()
                raise
            return store
        refuse_other_format(p, "data set (SQLite)", SUFFIXES)
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise StoreError(f"cannot create {p}: {err.strerror or err}") from err
        db = cls._connect(p)
        cls._enable_wal(db)
        full = {"format": FORMAT, "format_version": FORMAT_VERSION, **meta}
        columns = Columns(settings.n_joints, settings.amplitude_columns)
        numeric = ", ".join(f'"{c}" REAL' for c in columns.numeric)
        try:
            with db:
                db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
                db.executemany(
                    "INSERT INTO meta VALUES (?, ?)", [(k, dumps(v)) for k, v in full.items()]
                )
                db.execute(
                    f"CREATE TABLE instances (idx INTEGER PRIMARY KEY, {numeric}, "
                    "status TEXT NOT NULL, worker TEXT)"
                )
        except sqlite3.OperationalError as err:  # another process created it, or a full disk
            db.close()
            hint = "is the disk full?" if "disk" in str(err) else "is another excite writing it?"
            raise StoreError(f"cannot create {p}: {err}; {hint}") from err
        store = cls(p, db, json.loads(dumps(full)))
        store._lock()
        return store

    def check_settings(self, settings: DatasetSettings, n_requested: int) -> None:
        """StoreError naming what differs unless this store was made with ``settings`` (and,
        for a sampler whose points depend on the count, the same ``n_requested``): the check
        before a store is resumed."""
        entries = settings.to_meta()
        now = {**entries, "n_requested": int(n_requested)}
        fingerprint_keys = (  # the robot by content: the same URDF may move to another path
            *(k for k in entries if k not in ("robot", "robot_model")),
            *(("n_requested",) if settings.sampler != "uniform" else ()),
        )
        stored = {**self.meta, **self.settings.to_meta()}  # settings read as this version
        diffs = [
            entry
            for k in fingerprint_keys
            for entry in _differences(
                k, finite(json.loads(dumps(stored.get(k)))), json.loads(dumps(now.get(k)))
            )
        ]
        if not diffs:
            return
        robot = self.settings.robot
        detail = "; ".join(
            robot_mismatch("it", robot, settings.robot) if k == "robot_hash"
            else f"{k}: file has {self._short(was)}, run has {self._short(new)}"
            for k, was, new in diffs[:SHOWN_DIFFERENCES]
        )  # fmt: skip
        if len(diffs) > SHOWN_DIFFERENCES:
            detail += f"; and {len(diffs) - SHOWN_DIFFERENCES} more"
        raise StoreError(f"{self.path} was made with other settings ({detail}); use another file")

    @property
    def polished_from(self) -> dict[str, Any] | None:
        """What this store is a polish of (``excite dataset polish``: its source and neighbour
        count), or None for a data set solved from random starts."""
        found = self.meta.get("polished_from")
        return found if isinstance(found, dict) else None

    @staticmethod
    def _short(value: Any) -> str:
        text = json.dumps(value)
        return text if len(text) < 60 else text[:57] + "..."

    @contextmanager
    def _transaction(self) -> Iterator[None]:
        """One committed transaction; a failed write (a full disk) is a StoreError, and what
        was committed before stays."""
        try:
            with self._db:
                yield
        except sqlite3.DatabaseError as err:
            raise StoreError(
                f"cannot write {self.path}: {err} (is the disk full?); the instances stored so "
                "far are kept, run the same command again to resume"
            ) from err

    def set_meta(self, key: str, value: Any) -> None:
        """Update one metadata entry (only for entries outside the settings fingerprint)."""
        with self._transaction():
            self._db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, dumps(value)))
        self.meta[key] = json.loads(dumps(value))

    def done_indices(self) -> set[int]:
        """Indices of finished instances; rows that ended in an error are retried on resume."""
        rows = self._db.execute("SELECT idx FROM instances WHERE status NOT LIKE 'error:%'")
        return {int(r[0]) for r in rows}

    def write(self, row: Mapping[str, Any]) -> None:
        """Store one finished instance in its own transaction; a retried error row is replaced."""
        cols = self.columns.all
        values = [row.get(c) for c in cols]
        placeholders = ", ".join("?" for _ in cols)
        names = ", ".join(f'"{c}"' for c in cols)
        with self._transaction():
            self._db.execute(
                f"INSERT OR REPLACE INTO instances ({names}) VALUES ({placeholders})", values
            )

    def count(self, status: str | None = None) -> int:
        if status is None:
            return int(self._db.execute("SELECT COUNT(*) FROM instances").fetchone()[0])
        return int(
            self._db.execute(
                "SELECT COUNT(*) FROM instances WHERE status = ?", (status,)
            ).fetchone()[0]
        )

    def status_counts(self) -> dict[str, int]:
        rows = self._db.execute("SELECT status, COUNT(*) FROM instances GROUP BY status").fetchall()
        return {str(s): int(c) for s, c in rows}

    def rows(self) -> Iterator[tuple[Any, ...]]:
        yield from self._db.execute(
            "SELECT "
            + ", ".join(f'"{c}"' for c in self.columns.all)
            + " FROM instances ORDER BY idx"
        )

    def arrays(self, status: str | None = "ok") -> dict[str, Array]:
        """Columns as arrays, rows ordered by idx; ``status=None`` keeps every row.

        Keys: idx (M,), q0 (M, n), amplitudes (M, 2P) in solver-vector order, f, cond, sigma_min,
        iterations, time_s, torque_ratio, min_clearance (m), regressor_cond (M,) (NaN where not
        checked or not stored), status (M,) strings, worker (M,) strings.
        """
        cols = self.columns
        data = [r for r in self.rows() if status is None or r[-2] == status]
        n, p = cols.n_joints, len(cols.amplitude_names)
        table = np.array([[np.nan if v is None else v for v in r[1:-2]] for r in data], dtype=float)
        table = table.reshape(len(data), len(cols.numeric))
        results = {name: table[:, n + p + i] for i, name in enumerate(cols.results)}
        for name in OPTIONAL_RESULTS:
            results.setdefault(name, np.full(len(data), np.nan))
        return {
            "idx": np.array([r[0] for r in data], dtype=int),
            "q0": table[:, :n],
            "amplitudes": table[:, n : n + p],
            **results,
            "status": np.array([r[-2] for r in data], dtype=str),
            "worker": np.array([r[-1] or "" for r in data], dtype=str),
        }

    def export(self, path: str | Path) -> Path:
        """Write all rows to .npz (arrays + meta JSON), .csv, or .parquet (needs pyarrow)."""
        out = Path(path)
        refuse_inputs(out, self.path)
        suffix = out.suffix.lower()
        if suffix not in (".npz", ".csv", ".parquet"):
            raise StoreError(f"unknown export format {suffix!r}; use .npz, .csv or .parquet")
        with atomic_output(out) as tmp:
            if suffix == ".npz":
                with tmp.open("wb") as fh:  # a handle: numpy adds no '.npz' to the temp name
                    np.savez_compressed(fh, meta=dumps(self.meta), **self.arrays(status=None))  # type: ignore[arg-type]
            elif suffix == ".csv":
                import csv

                with tmp.open("w", newline="") as fh:
                    writer = csv.writer(fh)
                    writer.writerow(self.columns.all)
                    writer.writerows(self.rows())
            else:
                self._write_parquet(tmp)
        return out

    def _write_parquet(self, path: Path) -> None:
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError as err:
            raise StoreError("Parquet export needs pyarrow: pip install pyarrow") from err
        rows = list(self.rows())
        columns = {name: [r[i] for r in rows] for i, name in enumerate(self.columns.all)}
        table = pa.table(columns).replace_schema_metadata({"excite": dumps(self.meta)})
        pq.write_table(table, path)

    def close(self) -> None:
        """Close the file. The writer's close folds the write-ahead log back into it (rollback
        journal until it is written again): the finished data set is one file, to copy as it
        is, and readers then leave no -wal and -shm files beside it. (While another process
        reads it, it stays in WAL mode, as consistent.)"""
        if self._lock_handle is not None:
            try:
                self._db.execute("PRAGMA journal_mode=DELETE")
            except sqlite3.OperationalError:
                pass  # locked by a reader
        self._db.close()
        if self._lock_handle is not None:
            self._lock_handle.close()  # releases the writer's lock
            self._lock_handle = None

    def __enter__(self) -> DatasetStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
