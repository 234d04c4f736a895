"""Per-call times of the design objective and its gradient, for bench_regressor: run as a
script in a fresh process against whichever excite is importable (this tree's, or an older
commit's through PYTHONPATH), so that today's core and a baseline are timed alike.

    python bench/_objective_timing.py CALLS MIN_S Q0_JSON X_JSON
        -> JSON {"value_us": .., "gradient_us": .., "f": ..}
"""

from __future__ import annotations

import json
import sys

import _common
import numpy as np

from excite.excitation import ExcitationObjective
from excite.robot import load_robot


def main() -> None:
    calls, min_s = int(sys.argv[1]), float(sys.argv[2])
    q0, x = (np.array(json.loads(arg), dtype=float) for arg in sys.argv[3:5])
    objective = ExcitationObjective(load_robot("ur5e"), q0)

    def median_us(fn) -> float:  # type: ignore[no-untyped-def]
        return float(np.median(_common.call_times(lambda _: fn(x), [None], calls, min_s)) * 1e6)

    out = {
        "value_us": median_us(objective.value),
        "gradient_us": median_us(objective.value_and_grad),
        "f": objective.value(x),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
