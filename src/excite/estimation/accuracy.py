"""How far an estimate is from the truth, in the quantities a user reads: mass, COM, inertia.

The paper's metric ||phi_hat - phi|| / ||phi|| is dominated by the mass (||phi|| ~ m, inertia
entries ~ 1e-2 kg m^2), so the mass (%), the COM (mm) and the inertia about the COM (%) are
reported beside it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from excite._validation import as_float_array
from excite.exceptions import InvalidValueError
from excite.rigid_body.inertia import InertialParameters


@dataclass(frozen=True)
class PayloadError:
    """Errors of an estimate: ``paper`` ||phi_hat - phi|| / ||phi|| (fraction), ``mass_pct``
    |m_hat - m| / m (%), ``com_mm`` |c_hat - c| (mm), ``inertia_com_pct`` the Frobenius norm of
    the error of the inertia about the COM relative to the true one's (%); where the estimate
    has no positive mass it has no COM: those two are inf (a median then counts it as the worst,
    which a nan would make nan)."""

    paper: float
    mass_pct: float
    com_mm: float
    inertia_com_pct: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def relative_error(phi_hat: ArrayLike, phi_true: ArrayLike) -> float:
    """The paper's accuracy ||phi_hat - phi|| / ||phi|| of phi_hat (10,) against phi_true (10,)."""
    a = as_float_array(phi_hat, "phi_hat", (10,))
    b = as_float_array(phi_true, "phi_true", (10,))
    size = float(np.linalg.norm(b))
    if size == 0:
        raise InvalidValueError("phi_true is zero: the relative error of an estimate is undefined")
    return float(np.linalg.norm(a - b) / size)


def payload_error(phi_hat: ArrayLike, phi_true: ArrayLike) -> PayloadError:
    """:class:`PayloadError` of an estimate phi_hat (10,) against phi_true (10,), eq. (2) order."""
    hat = as_float_array(phi_hat, "phi_hat", (10,))
    true = InertialParameters.from_phi(as_float_array(phi_true, "phi_true", (10,)), check=False)
    paper = relative_error(hat, true.to_phi())
    if hat[9] <= 0:
        mass_pct = 100.0 * abs(float(hat[9]) - true.mass) / true.mass
        return PayloadError(paper, mass_pct, float("inf"), float("inf"))
    est = InertialParameters.from_phi(hat, check=False)
    return PayloadError(
        paper=paper,
        mass_pct=100.0 * abs(est.mass - true.mass) / true.mass,
        com_mm=1e3 * float(np.linalg.norm(est.com - true.com)),
        inertia_com_pct=100.0
        * float(
            np.linalg.norm(est.inertia_com - true.inertia_com) / np.linalg.norm(true.inertia_com)
        ),
    )
