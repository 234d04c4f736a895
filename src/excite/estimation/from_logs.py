"""Estimating a payload from recorded runs: the log with the payload, and either the robot's
link model or a second log of the same trajectory without the payload (the baseline)."""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._jit import kernel_array
from excite._validation import real_number
from excite.dynamics.inverse import inverse_dynamics
from excite.dynamics.regressor import payload_regressor
from excite.estimation.checks import (
    STRUCTURE_LIMIT,
    off_gain,
    residual_structure,
    torque_gains,
)
from excite.estimation.estimators import Method, PayloadEstimate
from excite.estimation.logs import MIN_SAMPLES, JointLog, read_log
from excite.estimation.noise import (
    BLOCK,
    TorqueNoise,
    estimate_noise_aware,
    residual_rms,
    residuals,
)
from excite.estimation.uncertainty import Z95
from excite.exceptions import EstimationError, InvalidValueError, LogError, RobotMismatchError
from excite.rigid_body.inertia import InertialParameters
from excite.robot import as_robot
from excite.robot.model import RobotModel

Array = NDArray[np.float64]


FRICTION_SMOOTHING = 0.01  # rad/s: Coulomb friction is modelled as tanh(dq / this)
# a residual below this fraction of the log's largest torques (RMS) is numerical, not a misfit
LOG_PRECISION = 1e-6
KEPT_BYTES = 16e6  # regressor rows kept whole up to this size (~33k samples of a 6-joint arm)
VALIDATION_CHI2 = 2.0  # mean squared residual / sigma^2 of the other run above which it fails
QUANTITY_NAMES = {
    "mass": "the mass",
    "com": "the centre of mass",
    "inertia_com": "the inertia about the centre of mass",
}
Friction = Literal["none", "viscous+coulomb", "viscous+coulomb+offset"]


@dataclass(frozen=True, eq=False)
class LogEstimate:
    """A payload estimate from a log: the estimate, the log (the first, when several runs were
    estimated together: ``logs`` has them all), where tau without the payload came from
    (``source``), the payload in each requested frame, the noise model used (None:
    unweighted), the friction estimated with it (per joint, N m s/rad, N m, N m) and the
    warnings raised on the way."""

    estimate: PayloadEstimate
    log: JointLog
    source: str
    frames: dict[str, InertialParameters]
    warnings: tuple[str, ...] = field(default=())
    noise: TorqueNoise | None = None
    friction: dict[str, list[float]] = field(default_factory=dict)
    structure: Array | None = None
    validation: dict[str, Any] | None = None
    logs: tuple[JointLog, ...] = ()
    robot: tuple[str, str] = ("", "")  # name and content hash of the robot estimated with

    @property
    def samples(self) -> int:
        """Samples of all the runs estimated together."""
        return sum(len(run.t) for run in self.logs or (self.log,))

    def to_dict(self) -> dict[str, Any]:
        """The payload per frame, its uncertainty and how it was obtained, as JSON-able values."""
        est = self.estimate
        out: dict[str, Any] = {
            name: {
                "mass": body.mass,
                "com": body.com.tolist(),
                "inertia_com": body.inertia_com.tolist(),
            }
            for name, body in self.frames.items()
        }
        if est.uncertainty is not None:
            out["uncertainty"] = est.uncertainty.to_dict()
        if self.friction:
            out["friction"] = self.friction
        if self.validation is not None:
            out["validation"] = self.validation
        out["info"] = {
            "method": est.method,
            "rank": est.rank,
            "cond": est.cond,
            "status": est.status,
            "consistent": est.consistent,
            "identified": est.identified,
            "samples": self.samples,
            "logs": [str(run.path) for run in self.logs or (self.log,)],
            "robot": self.robot[0],
            "robot_hash": self.robot[1],
            "covariance": None if est.covariance is None else est.covariance.tolist(),
            "torque_source": self.source,
            "differentiated": self.log.differentiated,
            "residual_rms": est.residual_rms,
            "chi2": est.chi2,
            "noise": None if self.noise is None else self.noise.to_dict(),
            "residual_structure": None if self.structure is None else self.structure.tolist(),
            "not_identified": []
            if est.uncertainty is None
            else list(est.uncertainty.not_identified),
            "warnings": list(self.warnings),
        }
        return out


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix (3, 3) of fixed-axis x-y-z roll, pitch, yaw angles, rad."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", [roll, pitch, yaw]).as_matrix()


@dataclass(frozen=True, eq=False)
class LogRows:
    """The regressor rows of a log (RegressorRows): Y_L, then per joint
    [dq, tanh(dq / FRICTION_SMOOTHING)] and an offset when friction is estimated. The noise
    model's torque scale is |tau'| of the log (less an estimate's friction, when friction is
    estimated), or sqrt(tau'^2 + tau_base^2) with a baseline log (both logs' noise counts).

    Rows of up to KEPT_BYTES are made once, by the numpy regressor, and kept (the estimate
    reads them several times; numpy needs no compiled kernel, whose loading would cost a fresh
    process about a second); longer logs are made a block at a time by the compiled kernel, on
    every read, so that memory does not grow with them."""

    model: RobotModel
    log: JointLog
    tau: Array
    friction: Friction = "none"
    baseline: JointLog | None = None

    def torque_scale(
        self, samples: slice, x: Array | None = None, regressor: Array | None = None
    ) -> Array:
        """|tau'| of the run, or given an estimate x the fitted rigid-body torque there, tau' less
        the residual and the friction, tau' - tau_L + Y_L phi: weights from the measured torque
        favour the samples whose noise lowers |tau'| (2000 samples: the mass ~1.6 std low)."""
        tau = self.log.tau[samples]
        if x is not None:
            rows = self.regressor(samples) if regressor is None else regressor
            fitted = (rows[:, :10] @ x[:10]).reshape(tau.shape)
            tau = tau - self.tau[samples] + fitted
        if self.baseline is None:
            return np.abs(tau)
        return np.hypot(tau, self.baseline.tau[samples])

    @property
    def columns(self) -> int:
        """Unknowns per row: phi's 10 and the friction terms."""
        terms = {"none": 0, "viscous+coulomb": 2, "viscous+coulomb+offset": 3}[self.friction]
        return 10 + terms * self.model.n_joints

    @cached_property
    def _kept(self) -> Array | None:
        """All rows, when they fit in KEPT_BYTES (None otherwise)."""
        count = len(self.log.t)
        if count * self.model.n_joints * self.columns * 8 > KEPT_BYTES:
            return None
        return self._rows(slice(0, count), reference=True)

    def regressor(self, samples: slice) -> Array:
        kept = self._kept
        if kept is None:
            return self._rows(samples, reference=False)
        start, stop, _ = samples.indices(len(self.log.t))
        n = self.model.n_joints
        return kept[start * n : stop * n]

    def _friction_terms(self, dq: Array) -> list[Array]:
        """The friction columns' factors per joint at velocities dq (T, n): dq, tanh(dq / s)
        and (with an offset) ones, each (T, n)."""
        terms = [dq, np.tanh(dq / FRICTION_SMOOTHING)]
        if self.friction.endswith("offset"):
            terms.append(np.ones_like(dq))
        return terms

    def _rows(self, samples: slice, reference: bool) -> Array:
        q, dq, ddq = (kernel_array(x[samples]) for x in (self.log.q, self.log.dq, self.log.ddq))
        y = payload_regressor(self.model, q, dq, ddq, reference=reference)
        if self.friction == "none":
            return y
        n = self.model.n_joints
        terms = self._friction_terms(dq)
        extra = np.zeros((len(dq), n, len(terms) * n))
        for k, term in enumerate(terms):
            extra[:, np.arange(n), k * n + np.arange(n)] = term
        return np.hstack([y, extra.reshape(-1, len(terms) * n)])


def _in_blocks(func: Callable[[slice], Array], count: int, n: int) -> Array:
    """func over samples in blocks of noise.BLOCK, stacked (count, n): bounded memory."""
    out = np.empty((count, n))
    for start in range(0, count, BLOCK):
        samples = slice(start, min(start + BLOCK, count))
        out[samples] = func(samples)
    return out


def _common_rows(log: JointLog, baseline: JointLog) -> tuple[JointLog, JointLog]:
    """A log and its baseline on the time stamps they share: a log without velocities loses its
    low-pass's edges (``signals.differentiate``), so one logged with velocities and one without
    cover different spans of the same run."""
    if log.t.shape == baseline.t.shape:
        return log, baseline
    low, high = max(log.t[0], baseline.t[0]), min(log.t[-1], baseline.t[-1])
    tol = 1e-9 * max(1.0, abs(high))
    kept = [(r.t >= low - tol) & (r.t <= high + tol) for r in (log, baseline)]
    if kept[0].sum() != kept[1].sum() or kept[0].sum() < MIN_SAMPLES:
        return log, baseline  # no common grid: _load_torques says so

    def rows(r: JointLog, keep: NDArray[np.bool_]) -> JointLog:
        return replace(r, t=r.t[keep], q=r.q[keep], dq=r.dq[keep], ddq=r.ddq[keep], tau=r.tau[keep])

    return rows(log, kept[0]), rows(baseline, kept[1])


def _load_torques(
    model: RobotModel, log: JointLog, baseline: JointLog | None, q_tolerance: float
) -> tuple[Array, str]:
    """tau_L (T, n) = measured tau' minus tau without the payload, and where tau without the
    payload is from."""
    if baseline is None:
        load = _in_blocks(
            lambda s: log.tau[s] - inverse_dynamics(model, log.q[s], log.dq[s], log.ddq[s]),
            len(log.t),
            model.n_joints,
        )
        return load, f"link model of {model.name}"
    if baseline.t.shape != log.t.shape or np.max(np.abs(baseline.t - log.t)) > 1e-6:
        raise InvalidValueError(
            "the baseline log must have the same time stamps as the payload log (each t from "
            "the start of the same trajectory)"
        )
    gap = max(float(np.max(np.abs(baseline.q[:, j] - log.q[:, j]))) for j in range(log.n_joints))
    if gap > q_tolerance:
        raise InvalidValueError(
            f"the baseline log follows another trajectory (max |q - q_baseline| = {gap:.3g} rad)"
        )
    return log.tau - baseline.tau, f"baseline log {baseline.path}"


def _noise_of(noise: str | TorqueNoise | None, n_joints: int) -> tuple[bool, TorqueNoise | None]:
    """(weighted, given model) from 'fit', 'none', a TorqueNoise or its text form."""
    if isinstance(noise, TorqueNoise):
        return True, noise
    if noise in (None, "fit"):
        return True, None
    if noise == "none":
        return False, None
    try:
        return True, TorqueNoise.parse(str(noise), n_joints)
    except InvalidValueError as err:  # the model's forms, and fit and none
        raise InvalidValueError(
            f"{err}; or 'fit' (a model fitted to the residuals) or 'none'"
        ) from None


def estimate_from_logs(
    model: RobotModel,
    log: str | Path | Sequence[str | Path],
    baseline: str | Path | Sequence[str | Path] | None = None,
    method: Method = "lmi",
    tool_frame: ArrayLike | None = None,
    q_tolerance: float = 0.01,
    noise: str | TorqueNoise | None = "fit",
    friction: Friction = "none",
    validate: str | Path | None = None,
) -> LogEstimate:
    """Estimate the payload from a CSV log (see :mod:`~excite.estimation.logs`), or from the
    logs of several runs with the same payload together (a list: one noise model, the rows of
    all; e.g. a run designed with :func:`prior_information` after a first one).

    baseline: a log of the same trajectory without the payload (one per log) (then the link
    model is not needed; it cancels, and so does joint friction, which depends on the motion
    only); otherwise ``model``'s link parameters give tau without the payload.
    tool_frame: x, y, z, roll, pitch, yaw (m, rad) of a tool frame in the payload frame; the
    payload is then also reported there. q_tolerance: max |q - q_baseline|, rad.
    noise: 'fit' (a per-joint noise model a + b |tau'| fitted from the residuals: FGLS),
    'none' (unweighted), or a given model ('rel:0.01', 'abs:0.5,...', a TorqueNoise).
    friction: also estimate viscous and Coulomb friction (and an offset) per joint, link-model
    mode only. validate: a log of another run with the same payload (link-model mode): the
    estimate must predict its torques to within the noise.
    """
    model = as_robot(model)
    if friction not in get_args(Friction):
        raise InvalidValueError(f"friction must be one of {get_args(Friction)}, got {friction!r}")
    tolerance = real_number(q_tolerance)
    if tolerance is None or not (np.isfinite(tolerance) and tolerance > 0):
        raise InvalidValueError(f"q_tolerance must be a positive angle (rad), got {q_tolerance!r}")
    if validate is not None and baseline is not None:
        raise InvalidValueError("--validate predicts with the link model: drop --baseline")
    if friction != "none" and baseline is not None:
        raise InvalidValueError(
            "friction cancels between a log and its baseline (same motion): drop --friction"
        )
    weighted, given = _noise_of(noise, model.n_joints)
    paths, base_paths = (
        _paths(log, "log"),
        None if baseline is None else _paths(baseline, "baseline"),
    )
    if base_paths is not None and len(base_paths) != len(paths):
        raise InvalidValueError(
            f"give one baseline log per log: {len(paths)} logs, {len(base_paths)} baselines"
        )
    runs, bases, loads, each, noted = [], [], [], [], []
    for k, path in enumerate(paths):
        with warnings.catch_warnings(record=True) as reading:  # e.g. jittering time stamps
            warnings.simplefilter("always")
            run = read_log(path, model.n_joints)
            base = None if base_paths is None else read_log(base_paths[k], model.n_joints)
        noted += [str(w.message) for w in reading]
        for recorded in (run, base):
            if recorded is not None:
                _check_robot(model, recorded)
                check_plausible(model, recorded)
        if base is not None:
            run, base = _common_rows(run, base)
            if np.array_equal(run.tau, base.tau):  # the load torque would be 0: garbage
                raise InvalidValueError(
                    f"the baseline {base.path} holds the same torques as the log {run.path} (a "
                    f"copy, or it is the log {run.path} itself): the baseline is a run of the "
                    "same trajectory without the payload"
                )
        tau_load, source = _load_torques(model, run, base, q_tolerance)
        each.append(LogRows(model, run, tau_load, friction, base))
        _check_torque_scale(each[-1])
        runs.append(run)
        bases.append(base)
        loads.append(tau_load)
    _refuse_repeated_runs(runs)
    rows = each[0] if len(runs) == 1 else _stacked(model, runs, loads, bases, friction)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            est, used = estimate_noise_aware(rows, method, given, weighted=weighted)
        except EstimationError as err:  # the rank warning explains a solver failure
            notes = "; ".join(str(w.message) for w in caught)
            raise EstimationError(f"{err}{' (' + notes + ')' if notes else ''}") from err
    if est.payload is None:
        raise EstimationError(
            "the estimate has no positive mass; the log does not identify the payload "
            "(try method lmi)"
        )
    _check_torque_gains(rows, runs, est)
    structure = _structure(rows, runs, est, used)
    warned = noted + [str(w.message) for w in caught] + _warnings(model, est, used, structure)
    check = (
        None if validate is None else _validation(model, est, used, validate, friction, q_tolerance)
    )
    if check is not None and check["warning"]:
        warned.append(check["warning"])
    frames = {"payload": est.payload}
    if tool_frame is not None:
        pose = np.asarray(tool_frame, dtype=float)
        if pose.shape != (6,) or not np.all(np.isfinite(pose)):
            raise InvalidValueError("the tool frame takes x,y,z,roll,pitch,yaw (m, rad)")
        frames["tool"] = est.in_tool_frame(rotation_rpy(*pose[3:]), pose[:3])
    names = ("viscous", "coulomb", "offset")
    extra = est.extra.reshape(-1, model.n_joints)
    fric = {names[k]: extra[k].tolist() for k in range(len(extra))}
    if len(runs) > 1:
        source += f" ({len(runs)} runs)"
    return LogEstimate(
        est,
        runs[0],
        source,
        frames,
        tuple(warned),
        used,
        fric,
        structure,
        check,
        tuple(runs),
        (model.name, model.content_hash),
    )


def _paths(given: str | Path | Sequence[str | Path], what: str) -> list[str | Path]:
    """One path or several as a list; InvalidValueError for an empty list."""
    paths = [given] if isinstance(given, (str, Path)) else list(given)
    if not paths:
        raise InvalidValueError(f"give at least one {what} file")
    seen = [Path(p).resolve() for p in paths]
    twice = [str(p) for k, p in enumerate(paths) if seen[k] in seen[:k]]
    if twice:  # the same run twice would claim twice its information
        raise InvalidValueError(f"{what} {twice[0]} is given twice: each run once")
    copy = _same_content(seen)
    if copy is not None:
        raise InvalidValueError(
            f"{what} {paths[copy[1]]} holds the same bytes as {paths[copy[0]]}: a copy of one "
            "run would claim twice its information; give each run once"
        )
    return paths


def _digest(path: Path, chunk: int = 1 << 20) -> bytes:
    """SHA-256 of a file, read a megabyte at a time (a log may be hundreds of MB)."""
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        while block := handle.read(chunk):
            digest.update(block)
    return digest.digest()


def _same_content(paths: list[Path]) -> tuple[int, int] | None:
    """The first pair (i, j), i < j, of existing files with the same content (compared by hash
    only where the sizes are equal), or None."""
    sizes = [p.stat().st_size if p.is_file() else -1 for p in paths]
    digests: dict[int, bytes] = {}
    for j, size in enumerate(sizes):
        for i in range(j):
            if size < 0 or sizes[i] != size:
                continue
            for k in (i, j):
                if k not in digests:
                    digests[k] = _digest(paths[k])
            if digests[i] == digests[j]:
                return i, j
    return None


def _stacked(
    model: RobotModel,
    runs: list[JointLog],
    loads: list[Array],
    bases: list[JointLog | None],
    friction: Friction,
) -> LogRows:
    """The rows of several runs as one LogRows (their samples concatenated, in run order)."""

    def joined(logs: list[JointLog]) -> JointLog:
        t, q, dq, ddq, tau = (
            np.concatenate([getattr(run, name) for run in logs])
            for name in ("t", "q", "dq", "ddq", "tau")
        )
        return JointLog(logs[0].path, t, q, dq, ddq, tau, logs[0].differentiated)

    base = None if bases[0] is None else joined([b for b in bases if b is not None])
    return LogRows(model, joined(runs), np.concatenate(loads), friction, base)


def _validation(
    model: RobotModel,
    est: PayloadEstimate,
    noise: TorqueNoise | None,
    path: str | Path,
    friction: Friction,
    q_tolerance: float,
) -> dict[str, Any]:
    """How well the estimate predicts the torques of another run: residual RMS (N m), its
    chi2 against the noise model, the structure of the residual, and a warning if it fails."""
    other = read_log(path, model.n_joints)
    _check_robot(model, other)
    check_plausible(model, other)
    tau_load, _ = _load_torques(model, other, None, q_tolerance)
    rows = LogRows(model, other, tau_load, friction)
    x = np.concatenate([est.phi, est.extra])
    white = residuals(rows, x, noise)  # unweighted without a noise model
    chi2 = float("nan") if noise is None else float(np.mean(white**2))
    structure = residual_structure(white, other.q, float(np.mean(np.diff(other.t))))
    rms = residual_rms(rows, x)
    explained = 1.0 - rms**2 * tau_load.size / max(float(np.sum(tau_load**2)), 1e-300)
    warning = ""
    if chi2 > VALIDATION_CHI2 or np.nanmax(structure, initial=0.0) > STRUCTURE_LIMIT:
        warning = (
            f"the estimate does not predict {Path(path).name}: its residual is "
            f"{np.sqrt(chi2):.2g} times the noise model"
            + (
                f", with structure up to {np.nanmax(structure):.2g}x"
                if np.any(structure > STRUCTURE_LIMIT)
                else ""
            )
            + " (another payload, robot or friction in that run, or a wrong model)"
        )
    return {
        "log": str(path),
        "samples": len(other.t),
        "residual_rms": rms,
        "chi2": chi2,
        "explained": explained,
        "residual_structure": structure.tolist(),
        "warning": warning,
    }


def _reference(rows: LogRows) -> str:
    """What the torque without the payload of ``rows`` is from, for a message."""
    if rows.baseline is None:
        return f"the link model of {rows.model.name}"
    return f"the baseline log {rows.baseline.path}"


def _check_torque_scale(rows: LogRows) -> None:
    """LogError when the log's torques are, overall, a factor k outside GAIN_RANGE of the
    torques without the payload (the link model's or the baseline's) with any payload (and
    friction): tau' = k tau_0 + [Y_L, friction] psi fitted by least squares, each joint's rows
    weighted by 1 / its RMS torque, k explaining the residual as in :func:`off_gain`. Torques
    in mN m or kN m, or motor currents, on every joint. The rows a block at a time, reduced to
    their R factor (bounded memory)."""
    log, c = rows.log, rows.columns
    weight = 1.0 / np.maximum(_rms(log.tau), 1e-12 * max(float(_rms(log.tau).max()), 1e-300))
    r = np.zeros((0, c + 2))
    for start in range(0, len(log.t), BLOCK):
        samples = slice(start, min(start + BLOCK, len(log.t)))
        tau = log.tau[samples]
        block = np.column_stack(
            [rows.regressor(samples), (tau - rows.tau[samples]).ravel(), tau.ravel()]
        )
        block *= np.tile(weight, len(tau))[:, None]
        r = np.asarray(np.linalg.qr(np.vstack([r, block]), mode="r"), dtype=float)
    if len(r) < c + 2 or abs(r[c, c]) <= 1e-9 * float(np.linalg.norm(r[: c + 1, c])):
        return  # the torque without the payload is one the payload (and friction) could make
    k, rest = r[c, -1] / r[c, c], abs(r[c + 1, -1])
    better = np.sqrt(1.0 + ((r[c, -1] - r[c, c]) / rest) ** 2) if rest > 0 else np.inf
    if off_gain(np.array([k]), np.array([better]))[0]:
        raise LogError(
            f"{log.path}: the torques are {k:.3g} times those of {_reference(rows)} (over all "
            "joints, with the payload fitted): are they joint torques in N m (not mN m, kN m "
            "or motor currents), or is this another robot?"
        )


def _check_torque_gains(rows: LogRows, runs: list[JointLog], est: PayloadEstimate) -> None:
    """LogError naming each joint of a run whose measured torque is the torque fitted with the
    estimate times a gain outside GAIN_RANGE (:func:`torque_gains`, :func:`off_gain`; the
    estimate's covariance gives the fitted torque's own uncertainty, and without one nothing
    is checked): a joint's torque as a motor current or before its gear, its sign flipped,
    joints in another order, or (a log of positions only) t on another scale than its
    samples. ``rows`` holds the runs' samples one after the other; one run's residual at a
    time."""
    if est.covariance is None:
        return
    x, n, start = np.concatenate([est.phi, est.extra]), rows.model.n_joints, 0
    for run in runs:
        count = len(run.t)
        res, spread = np.empty((count, n)), np.zeros(n)  # spread: sum of var(Y phi), N m^2
        for first in range(0, count, BLOCK):
            samples = slice(start + first, start + min(first + BLOCK, count))
            y = rows.regressor(samples)
            fitted = (y @ x).reshape(-1, n)
            res[first : first + len(fitted)] = rows.tau[samples] - fitted
            var = np.einsum("ij,jk,ik->i", y[:, :10], est.covariance, y[:, :10])
            spread += var.reshape(-1, n).sum(axis=0)
        start += count
        match, gain, ratio = torque_gains(run.tau, res)
        energy = np.sum(res**2, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            significance = np.where(energy > 0, energy / spread, 0.0)
        significance[_rms(res) <= LOG_PRECISION * float(_rms(run.tau).max())] = 0.0  # numerical
        moved = match != np.arange(n)
        bad = np.flatnonzero(off_gain(gain, ratio, significance, moved))
        if bad.size:
            joints = ", ".join(
                f"tau{j + 1} is {gain[j]:.3g} times the torque fitted for "
                + (f"joint {match[j] + 1}" if moved[j] else "it")
                for j in bad
            )
            timing = " Is t's rate that of the samples (q is differentiated over it)?"
            raise LogError(
                f"{run.path}: {joints} (with {_reference(rows)} and the payload), which fits "
                f"{'it' if bad.size == 1 else 'each at least'} {float(ratio[bad].min()):.3g}x "
                "closer than as logged: are the joint's positions in rad and torques in N m "
                "(not degrees, motor currents or torques before the gear), with the robot's "
                "signs and joint order?"
                + (timing if run.differentiated else "")
                + " Or is this another robot?"
            )


def _refuse_repeated_runs(runs: list[JointLog]) -> None:
    """InvalidValueError when a run's torques are (to 1e-6 of their scale) those of an earlier
    run, or a stretch of them: the same run written again (other digits, without velocities,
    shifted in time), which would claim twice its information."""
    for j, run in enumerate(runs):
        for i in range(j):
            short, long = sorted((runs[i].tau, run.tau), key=len)
            tol = 1e-6 * max(float(np.abs(long).max()), 1e-300)
            starts = np.flatnonzero(np.all(np.abs(long - short[0]) <= tol, axis=1))
            if any(
                start + len(short) <= len(long)
                and np.all(np.abs(long[start : start + len(short)] - short) <= tol)
                for start in starts
            ):
                raise InvalidValueError(
                    f"log {run.path} holds the torques of {runs[i].path} (the same run, written "
                    "again): a copy of one run would claim twice its information; give each "
                    "run once"
                )


def _check_robot(model: RobotModel, recorded: JointLog) -> None:
    if recorded.info.get("robot_hash", model.content_hash) != model.content_hash:
        frame = recorded.info.get("payload_frame")
        hint = (
            f"; the log's payload frame is {frame!r}, this robot's {model.payload_frame!r}: "
            f"give --tip-link {frame}"
            if frame and frame != model.payload_frame
            else ""
        )
        raise RobotMismatchError(
            f"{recorded.path} was recorded with robot {recorded.info.get('robot', '?')!r} "
            f"(hash {recorded.info['robot_hash']}), not {model.name!r} "
            f"(hash {model.content_hash}): give the robot that made the log{hint}"
        )


def _structure(
    rows: LogRows, runs: list[JointLog], est: PayloadEstimate, noise: TorqueNoise | None
) -> Array:
    """Per joint, the RMS of the residual's structured part over its noise (residual_structure),
    the largest over the runs whose samples ``rows`` holds one after the other; 0 on a joint
    whose residual is within the numbers' precision (:data:`LOG_PRECISION` of the largest
    torques: a noise-free log, whose residual is the solver's tolerance, has no noise to
    compare it with)."""
    x = np.concatenate([est.phi, est.extra])
    res = residuals(rows, x, noise)
    ends = np.cumsum([len(run.t) for run in runs])
    structure = np.max(
        [
            residual_structure(part, run.q, float(np.mean(np.diff(run.t))))
            for part, run in zip(np.split(res, ends[:-1]), runs, strict=True)
        ],
        axis=0,
    )
    if not np.any(structure > STRUCTURE_LIMIT):
        return structure  # nothing to warn of: no second pass over the rows
    raw = res if noise is None else residuals(rows, x)
    scale = max(float(_rms(run.tau).max()) for run in runs)  # the arm's largest torques
    return np.where(_rms(raw) <= LOG_PRECISION * scale, 0.0, structure)


def _rms(values: Array) -> Array:
    """Per column (n,), the RMS of values (T, n)."""
    return np.asarray(np.sqrt(np.mean(values**2, axis=0)), dtype=float)


def _warnings(
    model: RobotModel, est: PayloadEstimate, noise: TorqueNoise | None, structure: Array
) -> list[str]:
    """What the user must know before trusting the estimate: model checks and identifiability."""
    out = []
    rated, own = model.rated_payload, float(np.sum(model.link_phi[:, 9]))
    kg = None if est.payload is None else est.payload.mass
    if kg is not None and np.isfinite(rated) and kg > 2.0 * rated:
        out.append(
            f"the estimated mass {kg:.3g} kg is over twice the robot's rated "
            f"payload ({rated:g} kg): check the robot model, the units and the baseline"
        )
    elif kg is not None and not np.isfinite(rated) and own > 0 and kg > own:
        out.append(  # no serial arm carries more than itself: torques 1000x (mN m) and the like
            f"the estimated mass {kg:.3g} kg is more than the arm's own {own:.3g} kg (robot "
            f"{model.name!r} has no rated payload to compare with): check the robot model, the "
            "units (N m, not mN m) and the baseline"
        )
    if not est.consistent:
        out.append("the estimate is not physically consistent: try method lmi")
    bad = np.flatnonzero(structure > STRUCTURE_LIMIT)
    if bad.size:
        joints = ", ".join(f"{model.joint_names[j]} ({structure[j]:.2g}x)" for j in bad)
        out.append(
            "the torques do not fit the model: the residual follows the motion, beyond the "
            f"noise, on {joints}. A wrong link model or robot, or unmodelled friction "
            "(try --friction, or a baseline log): do not trust this estimate"
        )
    if noise is not None and not noise.fitted and est.chi2 > 1.5:
        out.append(
            f"the residuals are {np.sqrt(est.chi2):.2g} times the given noise model: the noise "
            "is larger than stated or the model does not fit"
        )
    if est.uncertainty is not None and est.uncertainty.no_payload:
        mass = est.uncertainty.mass
        out.append(
            f"no payload detected: the mass is {float(mass.value):.2g} +- "
            f"{Z95 * float(mass.std):.2g} kg (95 %), an interval that includes 0, so the centre "
            "of mass and the inertia about it are not defined; if a payload was attached, check "
            "the log and the baseline"
        )
    elif est.uncertainty is not None:
        for name in est.uncertainty.not_identified:
            rel = getattr(est.uncertainty, name).relative_std
            out.append(
                f"{QUANTITY_NAMES[name]} is not identified at this noise level "
                f"(relative std {rel:.0%}): a longer or more exciting run is needed"
            )
    return out


def check_plausible(model: RobotModel, log: JointLog) -> None:
    """LogError naming the likely cause when a log cannot be what ``model`` recorded in SI
    units: times in ms, positions outside the joint limits or velocities far beyond them
    (degrees?), torques far beyond the limits (mN m?), or velocities that are not the
    derivative of the positions."""
    step = float(np.mean(np.diff(log.t)))
    if step >= 0.5:
        unit, factor = next(
            ((u, f) for u, f in (("ms", 1e3), ("us", 1e6), ("ns", 1e9)) if step / f < 0.5),
            ("ns", 1e9),
        )
        raise LogError(
            f"{log.path}: the time step is {step:g} s ({1 / step:.3g} Hz); is t in {unit} "
            f"({factor / step:.4g} Hz)? Times must be in seconds"
        )
    margin = 0.05  # rad: a little tracking error past a limit is possible
    outside = (log.q < model.q_min - margin) | (log.q > model.q_max + margin)
    if outside.any():
        j = int(np.argmax(outside.any(axis=0)))
        raise LogError(
            f"{log.path}: q{j + 1} reaches {log.q[:, j][outside[:, j]][0]:.4g}, outside joint "
            f"{model.joint_names[j]!r} limits [{model.q_min[j]:.4g}, {model.q_max[j]:.4g}] rad; "
            "are the positions in degrees, or is this another robot?"
        )
    speed = np.array([np.abs(log.dq[:, j]).max() for j in range(log.n_joints)])  # per column
    fast = speed > 3.0 * model.dq_max
    if fast.any():
        j = int(np.argmax(fast))
        raise LogError(
            f"{log.path}: dq{j + 1} reaches {speed[j]:.4g}, over 3x joint "
            f"{model.joint_names[j]!r}'s limit {model.dq_max[j]:.4g} rad/s; are the velocities in "
            "degrees/s?"
        )
    peak = np.array([np.abs(log.tau[:, j]).max() for j in range(log.n_joints)])
    strong = peak > 3.0 * model.tau_max
    if strong.any():
        j = int(np.argmax(strong))
        over = np.flatnonzero(np.abs(log.tau[:, j]) > 3.0 * model.tau_max[j])
        cause = (
            f"a glitch in {over.size} of {len(log.t)} samples (the first at t = "
            f"{log.t[over[0]]:.6g} s)? Drop them"
            if over.size <= 0.01 * len(log.t)
            else "are the torques in mN m, or is this another robot?"
        )
        raise LogError(
            f"{log.path}: tau{j + 1} reaches {peak[j]:.4g}, over 3x joint "
            f"{model.joint_names[j]!r}'s torque limit {model.tau_max[j]:.4g} N m; {cause}"
        )
    if not log.differentiated:
        cross = power = 0.0
        for j in range(log.n_joints):  # one column at a time: temporaries of one column
            dq = log.dq[:, j]
            cross += float(np.gradient(log.q[:, j], log.t) @ dq)
            power += float(dq @ dq)
        scale = cross / max(power, 1e-300)
        if power > 1e-12 * len(log.t) and not 0.8 < scale < 1.25:
            hint = (
                " (t in ms?)"
                if scale < 0.01
                else " (degrees in q but not dq?)"
                if scale > 10
                else ""
            )
            raise LogError(
                f"{log.path}: dq is {1 / scale if scale else float('inf'):.3g} times the "
                f"derivative of q over t{hint}; the columns must be rad, rad/s, rad/s^2 and s"
            )
