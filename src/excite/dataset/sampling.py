"""Start configurations q0 for training data: uniform on a box Q (the paper), Sobol or Latin
hypercube (scipy.stats.qmc), and the per-instance random streams.

Instance i of a data set with seed s draws from ``np.random.default_rng(SeedSequence(s,
spawn_key=(i,)))``: its q0 (uniform sampler) and its solver starts depend on (s, i) only, so a
data set is the same whatever the number of workers, the executor, or the order of completion.
Starts that a predicate rejects (e.g. in collision) are redrawn from that instance's stream.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc

from excite.exceptions import InvalidValueError

Array = NDArray[np.float64]
Sampler = Literal["uniform", "sobol", "lhs"]
SAMPLERS: tuple[str, ...] = ("uniform", "sobol", "lhs")
MAX_REDRAWS = 1000  # a start still rejected after this many draws is kept (and fails its solve)


def instance_rng(seed: int, index: int) -> np.random.Generator:
    """The random stream of instance ``index`` of a data set with ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def sample_q0(
    n: int,
    low: Array,
    high: Array,
    seed: int,
    sampler: Sampler = "uniform",
    keep: Callable[[Array], NDArray[np.bool_]] | None = None,
) -> Array:
    """n start configurations (n, d) in the box [low, high] (d,), rad.

    ``uniform`` draws row i from instance i's own stream (so any prefix of a larger data set is
    the same); ``sobol`` (scrambled) and ``lhs`` fill the box more evenly but depend on n.
    keep: maps starts (m, d) to which are usable (m,); row i where it is False is redrawn
    uniformly from instance i's stream (after its first draw, for ``uniform``) until it is
    True, at most :data:`MAX_REDRAWS` times.
    """
    low, high = np.asarray(low, float), np.asarray(high, float)
    if n < 1:
        raise InvalidValueError(f"need at least one sample, got n = {n}")
    if np.any(high <= low):
        raise InvalidValueError("the sampling box needs high > low in every joint")
    d = low.size
    if sampler == "uniform":
        unit = np.array([instance_rng(seed, i).random(d) for i in range(n)])
    elif sampler == "sobol":
        unit = qmc.Sobol(d, scramble=True, seed=np.random.default_rng(seed)).random(n)
    elif sampler == "lhs":
        unit = qmc.LatinHypercube(d, seed=np.random.default_rng(seed)).random(n)
    else:
        raise InvalidValueError(f"unknown sampler {sampler!r}; use one of {SAMPLERS}")
    q = low + unit * (high - low)
    if keep is None:
        return q
    for i in np.flatnonzero(~np.asarray(keep(q), dtype=bool)):
        stream = instance_rng(seed, int(i))
        if sampler == "uniform":
            stream.random(d)  # the first draw: the rejected row itself
        for _ in range(MAX_REDRAWS):
            candidate = low + stream.random(d) * (high - low)
            if bool(keep(candidate[None, :])[0]):
                q[i] = candidate
                break
    return q
