"""Polishing a data set: each design re-solved from its neighbours' designs, kept if better.

A data set's designs are few-start solves of a rugged landscape: each is one local optimum of
several at its start q0. A neighbour's design, made at a start nearby, is often in a better
basin. :func:`polish` solves every design again from its own amplitudes and those of its nearest
neighbours (by start, angles modulo 2 pi), each moved to its q0 (Remark 2, then scaled into the
path constraints), under the data set's own settings, and writes the best into a new data set;
a design is only ever replaced by a better one (f lower by more than :data:`IMPROVEMENT_RTOL`).
The runs use the same workers, Dask cluster, progress and resumption as
:func:`excite.dataset.generate`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from excite._files import refuse_inputs
from excite.dataset.generation import Progress, Task, open_run, run_tasks
from excite.dataset.store import DatasetStore
from excite.exceptions import InvalidValueError, StoreError

Array = NDArray[np.float64]
NEIGHBOURS = 4  # designs each one is re-solved from, besides its own
# A re-solve counts (and is kept) as better only when f is lower by more than this, relative to
# |f|: a design solved again from its own amplitudes often comes back with f changed only in its
# last bits (rounding in the solver), which is the same design, not an improvement.
IMPROVEMENT_RTOL = 1e-9


def improved(f_new: ArrayLike, f_old: ArrayLike) -> NDArray[np.bool_]:
    """Whether each new f is lower than the old one by more than :data:`IMPROVEMENT_RTOL`
    relative to |f_old| (f may be negative: a -log det criterion)."""
    new, old = np.asarray(f_new, dtype=float), np.asarray(f_old, dtype=float)
    return np.asarray(new < old - IMPROVEMENT_RTOL * np.abs(old))


def polish(
    source: str | Path,
    out: str | Path,
    neighbours: int = NEIGHBOURS,
    workers: int | None = None,
    scheduler: Any = None,
    progress: Callable[[Progress], None] | None = None,
) -> DatasetStore:
    """Re-solve every solved design of data set ``source`` from itself and its ``neighbours``
    nearest designs into the new data set ``out`` (same settings and rows; an instance that did
    not end 'ok' is copied as it is): each row keeps the better of its design and the new one.

    workers, scheduler, progress: as for :func:`excite.dataset.generate`; an ``out`` left by an
    interrupted polish of the same source is resumed. Returns the open store.
    """
    if isinstance(neighbours, bool) or not isinstance(neighbours, int) or neighbours < 1:
        raise InvalidValueError(f"neighbours must be a positive integer, got {neighbours!r}")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise InvalidValueError(f"workers must be a positive integer, got {workers!r}")
    refuse_inputs(out, source)
    with DatasetStore.open(source) as src:
        settings, requested = src.settings, int(src.meta.get("n_requested", src.count()))
        columns = src.columns.all
        rows = [dict(zip(columns, row, strict=True)) for row in src.rows()]
        data = src.arrays(status=None)
    ok = np.flatnonzero(data["status"] == "ok")
    if ok.size < 2:
        raise InvalidValueError(
            f"{source} holds {ok.size} solved design(s): polishing needs at least 2"
        )
    count = min(neighbours, ok.size - 1)
    origin = {"source": str(source), "neighbours": count}
    q0, amplitudes, f = data["q0"][ok], data["amplitudes"][ok], data["f"][ok]
    index = data["idx"][ok]
    nearest = _neighbours(q0, settings.robot.prismatic, count)
    by_index = {int(r["idx"]): r for r in rows}
    before = dict(zip(index.tolist(), f.tolist(), strict=True))

    def keep(row: dict[str, Any]) -> dict[str, Any]:
        """The new row if it is better, else the original one."""
        i = int(row["idx"])
        better = row["status"] == "ok" and bool(improved(row["f"], before[i]))
        return row if better else by_index[i]

    with open_run(out, settings, requested, scheduler) as (db, client):
        _check_origin(db, origin)
        done = db.done_indices()
        for row in rows:  # what is not polished is copied
            if row["status"] != "ok" and int(row["idx"]) not in done:
                db.write(row)
        todo = [  # its own design first, then its neighbours'
            Task(int(index[i]), q0[i], settings.robot, settings,
                 (amplitudes[i], *(amplitudes[j] for j in nearest[i])))
            for i in range(ok.size)
            if int(index[i]) not in done
        ]  # fmt: skip
        skipped = ok.size - len(todo)
        state = Progress(total=ok.size, done=skipped, failed=0, skipped=skipped, elapsed=0.0)
        run_tasks(db, todo, state, workers, client, progress, keep)
    return db


def _neighbours(q0: Array, prismatic: NDArray[np.bool_], count: int) -> NDArray[np.intp]:
    """For each start q0 (M, n): the indices (M, count) of its ``count`` nearest other starts,
    a revolute joint's angle compared modulo 2 pi (as a point on the unit circle)."""
    turn = ~np.asarray(prismatic, dtype=bool)
    points = np.hstack([np.cos(q0[:, turn]), np.sin(q0[:, turn]), q0[:, ~turn]])
    _, found = cKDTree(points).query(points, count + 1)
    found = np.asarray(found).reshape(len(q0), count + 1)
    return np.array([row[row != i][:count] for i, row in enumerate(found)], dtype=np.intp)


def _check_origin(db: DatasetStore, origin: dict[str, Any]) -> None:
    """Mark a new polish with its origin; refuse to resume one of another source, or a data
    set that is not a polish."""
    found = db.polished_from
    if found is None and db.count() == 0:
        db.set_meta("polished_from", origin)
    elif found != origin:
        was = (
            "not a polish"
            if found is None
            else f"a polish of {found['source']} with {found['neighbours']} neighbours"
        )
        raise StoreError(
            f"{db.path} is {was}, not of {origin['source']} with {origin['neighbours']}: use "
            "another --out"
        )
