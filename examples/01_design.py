"""Design one exciting trajectory (Problem 1) for the UR5e and look at it."""

import numpy as np

import excite
from excite.robot import load_robot

model = load_robot("ur5e")
q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
result = excite.design(model, q0, rng=0)
print(
    f"f = {result.f:.4f}, cond = {result.cond:.4f}, sigma_min = {result.sigma_min:.3f}, {result.elapsed:.3f} s"
)
print("A =", result.amplitudes.A.round(4), " B =", result.amplitudes.B.round(4))
q, dq, ddq = result.trajectory.samples()  # (100, 6) each, t_j = j * 4 s / 100
y = excite.payload_regressor(model, q, dq, ddq)  # (600, 10), rows sample-major (eq. 7)
assert np.allclose(q[0], q0) and np.allclose(dq[0], 0.0)
print("Y_L", y.shape, "peak |ddq| on a dense grid:", result.peak.ddq.max().round(3), "rad/s^2")
