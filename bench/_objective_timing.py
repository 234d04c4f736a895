"""Per-call times of the design objective and its gradient, for bench_regressor: run as a
script in a fresh process against whichever excite is importable (this tree's, or an older
commit's through PYTHONPATH), so that today's core and a baseline are timed alike.

    python bench/_objective_timing.py CALLS MIN_S   -> JSON {"value_us": .., "gradient_us": ..}
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from excite.excitation import ExcitationObjective
from excite.robot import load_robot

Q0 = [0.1, -0.4, 0.3, 0.0, 0.2, 0.0]  # bench_regressor's Q0 and amplitudes (A, B)
X = [0.2, -0.1, 0.0, 0.1, -0.05, -0.05]


def median_us(fn, calls: int, min_s: float) -> float:  # type: ignore[no-untyped-def]
    for _ in range(20):
        fn()
    times: list[float] = []
    end = time.perf_counter() + min_s
    while len(times) < calls or time.perf_counter() < end:
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def main() -> None:
    calls, min_s = int(sys.argv[1]), float(sys.argv[2])
    objective = ExcitationObjective(load_robot("ur5e"), np.array(Q0))
    x = np.array(X)
    out = {
        "value_us": median_us(lambda: objective.value(x), calls, min_s),
        "gradient_us": median_us(lambda: objective.value_and_grad(x), calls, min_s),
        "f": objective.value(x),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
