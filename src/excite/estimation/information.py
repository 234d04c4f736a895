"""What runs already made know about the payload, for designing the next one (identify until
identified).

An estimate's covariance Sigma (10, 10) of phi says how much its runs told: their information
is Sigma^-1. The next run's, on a design grid of N' samples, is about (N / N') Y_L^T Y_L /
sigma^2 when it is logged like them (N samples, residual RMS sigma, N m). In the units of the
design criterion (Y_L^T Y_L on the grid) the runs made are therefore worth

    prior = (N' / N) sigma^2 Sigma^-1,

and the next trajectory is designed for the combined information Y_L^T Y_L + prior
(criterion 'noise', whose Y_L is already weighted by 1/sigma of the expected noise, takes
prior = (N' / N) Sigma^-1: ``weighted=True``)
(:meth:`excite.excitation.ExcitationObjective.with_prior`): it excites what the runs made left
uncertain. Estimating from all the logs together (``estimate_from_logs([first, second])``) then
gives the combined estimate.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from excite._files import require_file
from excite.estimation.from_logs import LogEstimate
from excite.exceptions import EstimationError, InvalidValueError, RobotMismatchError
from excite.robot.model import RobotModel

Array = NDArray[np.float64]


def prior_information(
    estimate: LogEstimate | Mapping[str, Any] | str | Path,
    samples: int,
    robot: RobotModel | None = None,
    weighted: bool = False,
) -> Array:
    """The information (10, 10) about phi of the runs behind ``estimate``, in the units of
    Y_L^T Y_L over ``samples`` samples of the next trajectory's design grid (see the module
    docstring); ``weighted``: in those of criterion 'noise' (Y_L rows divided by the noise's
    sigma), for a design under that criterion.

    estimate: a LogEstimate, its ``to_dict()``, or the path of that JSON (``excite estimate
    --json``). robot: when given, the estimate must have been made with it.
    """
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 1:
        raise InvalidValueError(
            f"samples (of the design grid) must be a positive integer, got {samples!r}"
        )
    info = estimate_info(estimate)
    if robot is not None and not info.get("robot_hash"):
        raise InvalidValueError(
            "the estimate does not say which robot made it (no robot_hash in its info): give "
            "the JSON that excite estimate --json wrote"
        )
    if robot is not None and info["robot_hash"] != robot.content_hash:
        raise RobotMismatchError(
            f"the estimate was made with robot {info.get('robot')!r} (hash "
            f"{info.get('robot_hash')}), not {robot.name!r} (hash {robot.content_hash})"
        )
    if info.get("covariance") is None:
        raise EstimationError(
            "the estimate has no covariance (its regressor is rank deficient): estimate from "
            "a more exciting run first"
        )
    try:
        covariance = np.asarray(info["covariance"], dtype=float)
    except (TypeError, ValueError):
        raise InvalidValueError(
            "the estimate's covariance must be a (10, 10) matrix of numbers"
        ) from None
    try:
        count, rms = int(info["samples"]), float(info["residual_rms"])
    except KeyError as err:
        raise InvalidValueError(f"the estimate's info has no {err}") from None
    except (TypeError, ValueError):
        raise InvalidValueError("the estimate's samples and residual_rms must be numbers") from None
    if isinstance(info["samples"], bool) or count != info["samples"] or count < 1:
        raise InvalidValueError(
            f"the estimate's samples must be a positive count, got {info['samples']!r}"
        )
    if covariance.shape != (10, 10):
        raise InvalidValueError(
            f"the estimate's covariance must be (10, 10), got {covariance.shape}"
        )
    if not np.all(np.isfinite(covariance)):
        raise InvalidValueError("the estimate's covariance holds NaN or inf")
    if not np.isfinite(rms) or rms <= 0:
        raise InvalidValueError(f"the estimate's residual_rms must be positive, got {rms:g} N m")
    information = check_covariance(covariance)
    units = 1.0 if weighted else rms**2  # the rows' noise: 1 once weighted by 1/sigma
    return np.asarray(samples / count * units * 0.5 * (information + information.T), dtype=float)


def check_covariance(covariance: Array) -> Array:
    """Sigma^-1 of an estimate's covariance Sigma (10, 10), which must be symmetric positive
    definite (a finite one; InvalidValueError where it is not a covariance, EstimationError
    where it is singular)."""
    scale = float(np.abs(covariance).max())
    if np.abs(covariance - covariance.T).max() > 1e-6 * scale:
        raise InvalidValueError("the estimate's covariance is not symmetric")
    sym = 0.5 * (covariance + covariance.T)
    eig = np.linalg.eigvalsh(sym)
    if eig[0] < -1e-12 * scale:
        raise InvalidValueError(
            f"the estimate's covariance is not positive semidefinite (smallest eigenvalue "
            f"{eig[0]:.3g})"
        )
    if eig[0] <= 0:
        raise EstimationError("the estimate's covariance is singular")
    return np.asarray(np.linalg.inv(sym), dtype=float)


def estimate_info(estimate: LogEstimate | Mapping[str, Any] | str | Path) -> Mapping[str, Any]:
    """The ``info`` block of an estimate, from the object, its dict or its JSON file."""
    if isinstance(estimate, LogEstimate):
        return dict(estimate.to_dict()["info"])
    if isinstance(estimate, (str, Path)):
        path = require_file(estimate, "estimate file", InvalidValueError)
        try:
            estimate = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise InvalidValueError(
                f"{path} is not the JSON of 'excite estimate --json': {err}"
            ) from None
    if not isinstance(estimate, Mapping) or not isinstance(estimate.get("info"), Mapping):
        raise InvalidValueError("not an estimate: the JSON of 'excite estimate --json' has 'info'")
    return estimate["info"]
