"""Warm plan() latency of one model over given start configurations, for bench_latency: run as a
script in a fresh process against whichever excite is importable (this tree's, or an older
commit's through PYTHONPATH), so that the planner now and at a baseline are timed alike.

    python bench/_plan_timing.py MODEL Q0_FILE PASSES
        -> JSON {"plan_us": [per q0, the least over the passes], "f": [per q0]}

MODEL: a model file, or "shipped" for the default one; Q0_FILE: a JSON list of start
configurations (rad).
"""

from __future__ import annotations

import json
import sys
import time
import warnings

import numpy as np
from threadpoolctl import threadpool_limits

from excite.learning import Planner


def main() -> None:
    model, q0_file, passes = sys.argv[1], sys.argv[2], int(sys.argv[3])
    q0s = [np.array(q, dtype=float) for q in json.loads(open(q0_file).read())]
    warnings.simplefilter("ignore")  # a scaled plan's warning, where the version has one
    with threadpool_limits(1):
        planner = Planner.load(None if model == "shipped" else model)
        for q0 in q0s[:20]:  # warm-up
            planner.plan(q0)
        best = np.full(len(q0s), np.inf)
        f = np.empty(len(q0s))
        for _ in range(passes):
            for i, q0 in enumerate(q0s):
                t0 = time.perf_counter()
                plan = planner.plan(q0)
                best[i] = min(best[i], time.perf_counter() - t0)
                f[i] = plan.f
    print(json.dumps({"plan_us": (best * 1e6).tolist(), "f": f.tolist()}))


if __name__ == "__main__":
    main()
