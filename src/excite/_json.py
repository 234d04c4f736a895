"""Strict JSON for files and output: no Infinity/NaN tokens, which JSON does not have."""

from __future__ import annotations

import json
from typing import Any

import numpy as np


def finite(value: Any) -> Any:
    """Copy of a JSON-able value with non-finite floats replaced by None (null)."""
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    if isinstance(value, np.generic):  # numpy scalars: the plain Python value
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def dumps(value: Any, **kwargs: Any) -> str:
    """json.dumps that writes non-finite floats as null and refuses anything else non-JSON."""
    return json.dumps(finite(value), allow_nan=False, **kwargs)
