"""How well an estimated payload is known: standard deviations and 95 % intervals of the mass,
the centre of mass and the inertia about the centre of mass, from samples of phi.

The samples come from the estimate's covariance (a Gaussian around phi, when no constraint is
active) or from a parametric bootstrap of the constrained estimator. A quantity is flagged "not
identified at this noise level" when its relative standard deviation exceeds
``IDENTIFIED_RTOL``: the mass relative to itself, the COM (as a vector) relative to the larger of
|c| and the payload's radius of gyration, the inertia about the COM (Frobenius norm) relative to
its own norm.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from excite.rigid_body.spatial import inertia_from_vector

Array = NDArray[np.float64]
IDENTIFIED_RTOL = 0.3
Z95 = 1.959963984540054  # two-sided 95 % quantile of the normal distribution
SAMPLES = 4000  # Gaussian samples for the derived quantities
QUANTITIES = ("mass", "com", "inertia_com")


@dataclass(frozen=True, eq=False)
class Spread:
    """One derived quantity: its value, standard deviation and 95 % interval (each of the
    quantity's shape), the relative standard deviation and whether it is identified."""

    value: Array
    std: Array
    low: Array
    high: Array
    relative_std: float

    @property
    def identified(self) -> bool:
        return bool(self.relative_std <= IDENTIFIED_RTOL)

    def to_dict(self) -> dict[str, Any]:
        return {
            "value": self.value.tolist(),
            "std": self.std.tolist(),
            "low": self.low.tolist(),
            "high": self.high.tolist(),
            "relative_std": self.relative_std,
            "identified": self.identified,
        }


@dataclass(frozen=True, eq=False)
class PayloadUncertainty:
    """Spread of the mass (kg, scalar), COM (m, (3,)) and inertia about the COM (kg m^2, (3, 3)),
    from ``samples`` draws (``method``: 'covariance' or 'bootstrap')."""

    mass: Spread
    com: Spread
    inertia_com: Spread
    method: str
    samples: int

    @property
    def no_payload(self) -> bool:
        """The mass's 95 % interval includes 0: no payload is detected (its COM and inertia
        are then not defined)."""
        return bool(self.mass.low <= 0.0)

    @property
    def not_identified(self) -> tuple[str, ...]:
        """Names of the quantities whose relative standard deviation exceeds IDENTIFIED_RTOL."""
        return tuple(q for q in QUANTITIES if not getattr(self, q).identified)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {q: getattr(self, q).to_dict() for q in QUANTITIES}
        out.update(method=self.method, samples=self.samples)
        return out


def _derived(phi: Array) -> tuple[Array, Array, Array]:
    """Mass (S,), COM (S, 3) and inertia about the COM (S, 3, 3) of phi samples (S, 10), m > 0."""
    mass = phi[:, 9]
    com = phi[:, 6:9] / mass[:, None]
    outer = com[:, :, None] * com[:, None, :]
    sq = np.einsum("si,si->s", com, com)[:, None, None]
    steiner = mass[:, None, None] * (sq * np.eye(3) - outer)
    return mass, com, inertia_from_vector(phi[:, :6]) - steiner


def _spread(value: Array, samples: Array, scale: float) -> Spread:
    std = samples.std(axis=0)
    rel = float(np.sqrt(np.sum(std**2)) / scale) if scale > 0 else float("inf")
    half = Z95 * std
    return Spread(np.asarray(value), std, value - half, value + half, rel)


def spread_from_samples(phi: Array, samples: Array, method: str) -> PayloadUncertainty:
    """Uncertainty of the payload phi (10,) (m > 0) from phi samples (S, 10) around it. Where
    more than 5 % of the samples have m <= 0 (no COM), the COM and the inertia about it count
    as unbounded; the mass, linear in phi, keeps its spread."""
    mass, com, inertia = (x[0] for x in _derived(phi[None, :]))
    good = samples[:, 9] > 0
    if good.mean() < 0.95:  # a mass this uncertain has no COM: only the mass is bounded
        com_s, inertia_s = (
            Spread(np.asarray(v), np.full(np.shape(v), np.inf), np.full(np.shape(v), -np.inf),
                   np.full(np.shape(v), np.inf), float("inf"))
            for v in (com, inertia)
        )  # fmt: skip
        mass_s = _spread(np.asarray(mass), samples[:, 9], abs(float(mass)))  # (linear in phi)
        return PayloadUncertainty(mass_s, com_s, inertia_s, method, len(samples))
    s_mass, s_com, s_inertia = _derived(samples[good])
    gyration = float(np.sqrt(max(np.trace(inertia), 0.0) / (2.0 * mass)))
    return PayloadUncertainty(
        _spread(np.asarray(mass), s_mass, abs(float(mass))),
        _spread(com, s_com, max(float(np.linalg.norm(com)), gyration)),
        _spread(inertia, s_inertia, float(np.linalg.norm(inertia))),
        method=method,
        samples=len(samples),
    )


def gaussian_samples(phi: Array, covariance: Array, count: int = SAMPLES, seed: int = 0) -> Array:
    """``count`` draws (count, 10) of N(phi, covariance) (a fixed seed: reports are repeatable)."""
    vals, vecs = np.linalg.eigh(0.5 * (covariance + covariance.T))
    root = vecs * np.sqrt(np.clip(vals, 0.0, None))
    rng = np.random.default_rng(seed)
    return phi + rng.standard_normal((count, len(phi))) @ root.T
