"""Fit a q0 -> amplitudes model on a data set and write it as a portable model file."""

from __future__ import annotations

import hashlib
import json
import warnings
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from excite import __version__
from excite.dataset.store import DatasetStore
from excite.exceptions import ExciteError, InvalidValueError
from excite.learning.modelfile import save_model_file
from excite.learning.models import MODELS
from excite.robot import load_robot
from excite.robot.model import RobotModel

Array = NDArray[np.float64]


def input_joints(model: RobotModel) -> list[int]:
    """Joints whose start position can change Y_L's singular values: all but joint 1 when its
    axis is parallel to gravity (rotating it only turns the whole motion about gravity)."""
    first = 1 if model.first_axis_vertical else 0
    return list(range(first, model.n_joints))


def dataset_id(store: DatasetStore, rows: int) -> str:
    """Content id of the training data: hash of the store's settings and the rows used."""
    text = json.dumps(
        {k: v for k, v in store.meta.items() if k != "excite_version"}, sort_keys=True
    )
    return hashlib.sha256(f"{text}|{rows}".encode()).hexdigest()[:16]


def train(
    store_path: str | Path,
    kind: str = "knn",
    out: str | Path | None = None,
    params: dict[str, Any] | None = None,
    n_train: int | None = None,
    candidates: int = 8,
    robot: RobotModel | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Fit model ``kind`` ('poly', 'gp', 'knn') on the first ``n_train`` solved instances (by
    index; default all) of a data set; write a model file to ``out`` if given.

    ``candidates``: for 'knn', how many neighbours the planner evaluates (1: plain nearest).
    Returns (estimator, metadata).
    """
    if kind not in MODELS:
        raise InvalidValueError(f"unknown model {kind!r}; use one of {sorted(MODELS)}")
    with DatasetStore.open(store_path) as store:
        data = store.arrays(status="ok")
        meta_ds = store.meta
        if n_train is not None:
            keep = data["idx"] < n_train
            data = {k: v[keep] for k, v in data.items()}
        if len(data["idx"]) < 2:
            raise ExciteError(
                f"{store_path} has only {len(data['idx'])} solved instances to train on"
            )
        ds_id = dataset_id(store, len(data["idx"]))
    model = robot or load_robot(meta_ds["robot"])
    if model.content_hash != meta_ds["robot_hash"]:
        raise ExciteError(
            f"{store_path} was made for another robot model (hash {meta_ds['robot_hash']})"
        )
    inputs = input_joints(model)
    estimator = MODELS[kind](**(params or {}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scikit-learn's GP convergence chatter
        estimator.fit(data["q0"][:, inputs], data["amplitudes"])
    meta = {
        "kind": kind,
        "params": estimator.get_params(),
        "robot": model.name,
        "robot_hash": model.content_hash,
        "spec": meta_ds["spec"],
        "limits": meta_ds["limits"],
        "solver": meta_ds["solver"],
        "per_joint": meta_ds["solver"]["per_joint"],
        "region": meta_ds["region"],
        "input_joints": inputs,
        "amplitude_columns": meta_ds["amplitude_columns"],
        "dataset_id": ds_id,
        "dataset_file": Path(store_path).name,
        "n_train": len(data["idx"]),
        "candidates": int(candidates) if kind == "knn" else 1,
        "excite_version": __version__,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    if out is not None:
        save_model_file(out, meta, estimator.to_arrays())
    return estimator, meta
