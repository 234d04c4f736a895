"""Helpers that convert user input to float arrays and raise clear errors."""

from __future__ import annotations

from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite.exceptions import InvalidTypeError, InvalidValueError, ShapeError

T = TypeVar("T")


def require_type(value: T, kind: type | tuple[type, ...], name: str) -> T:
    """``value`` if it is a ``kind`` (None too where ``kind`` includes ``type(None)``), else
    InvalidTypeError naming ``name``, the kind wanted and the one given."""
    if not isinstance(value, kind):
        kinds = kind if isinstance(kind, tuple) else (kind,)
        wanted = " or ".join("None" if k is type(None) else k.__name__ for k in kinds)
        raise InvalidTypeError(
            f"{name} must be a {wanted}, got {type(value).__name__} {value!r:.60}"
        )
    return value


def as_float_array(
    value: ArrayLike, name: str, shape: tuple[int | None, ...] | None = None
) -> NDArray[np.float64]:
    """Return ``value`` as a finite float64 array, checking its shape.

    ``shape`` may contain ``None`` for free dimensions; a leading ``...`` is not supported,
    use :func:`as_batch` for batched input.
    """
    if np.iscomplexobj(value):  # numpy would drop the imaginary part with a mere warning
        raise InvalidValueError(f"{name} must be real, got complex values")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InvalidValueError(f"{name} must be numeric, got {value!r:.80}") from err
    if shape is not None:
        if arr.ndim != len(shape) or any(
            want is not None and got != want for got, want in zip(arr.shape, shape, strict=True)
        ):
            want_txt = (
                "("
                + ", ".join("N" if s is None else str(s) for s in shape)
                + (",)" if len(shape) == 1 else ")")
            )
            raise ShapeError(f"{name} must have shape {want_txt}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise InvalidValueError(f"{name} contains NaN or inf")
    return arr


def frozen_float_array(
    value: ArrayLike, name: str, shape: tuple[int | None, ...] | None = None
) -> NDArray[np.float64]:
    """:func:`as_float_array` as a read-only copy: freezing never touches the caller's array."""
    arr = np.array(as_float_array(value, name, shape))
    arr.setflags(write=False)
    return arr


def as_batch(value: ArrayLike, name: str, n: int) -> NDArray[np.float64]:
    """Return ``value`` as a finite float array of shape (..., n)."""
    arr = as_float_array(value, name)
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise ShapeError(f"{name} must have shape (..., {n}), got {arr.shape}")
    return arr


def as_rng(rng: np.random.Generator | int | None, name: str = "rng") -> np.random.Generator:
    """A numpy Generator from a Generator, a non-negative integer seed, or None (fresh entropy)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None:
        return np.random.default_rng()
    if isinstance(rng, bool) or not isinstance(rng, int | np.integer) or rng < 0:
        raise InvalidValueError(
            f"{name} must be a numpy Generator or a non-negative integer seed, got {rng!r}"
        )
    return np.random.default_rng(int(rng))


def as_seed(rng: np.random.Generator | int, name: str = "rng") -> int:
    """A non-negative integer seed: the value itself, or one drawn from a Generator."""
    if isinstance(rng, np.random.Generator):
        return int(rng.integers(2**63))
    if isinstance(rng, bool) or not isinstance(rng, int | np.integer) or rng < 0:
        raise InvalidValueError(
            f"{name} must be a non-negative integer seed or a numpy Generator, got {rng!r}"
        )
    return int(rng)


def real_number(value: object) -> float | None:
    """``value`` as a float if it is a real number (a Python or numpy int or float, not a bool,
    a string or an array), else None."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        return None
    return float(value)


def fraction_below_one(value: object, name: str, meaning: str = "") -> float:
    """``value`` as a float in [0, 1) (a relative tolerance), else InvalidValueError naming
    ``name`` (and what it is relative to, ``meaning``)."""
    number = real_number(value)
    if number is None or not 0 <= number < 1:
        raise InvalidValueError(f"{name} must be a number in [0, 1){meaning}, got {value!r}")
    return number


def as_count(value: object, name: str) -> int:
    """A whole number, from an int or an integral float (JSON has one number type); ValueError
    naming ``name`` for anything else (2.5, True, 'three')."""
    if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value):
        raise ValueError(f"{name} must be a whole number, got {value!r}")
    return int(value)
