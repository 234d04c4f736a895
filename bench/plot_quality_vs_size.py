"""The figure of f/f* - 1 against the library size M (docs/quality_vs_size.png), from the
``quality_vs_size`` results of ``bench/results/bench_online.json``: the median, p90 and max
over the 400 test q0 at each measured M, and a power law (f/f* - 1 = c M^-a, least squares in
log-log on the medians) continued to M = 50,000 as a dashed line, labelled as a fit: what a
larger data set (issue #15's full-range one, made on a cluster) would buy if the trend holds.

    python bench/plot_quality_vs_size.py [--results FILE] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results" / "bench_online.json"
OUT = ROOT / "docs" / "quality_vs_size.png"
EXTRAPOLATE_TO = 50_000


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--results", type=Path, default=RESULTS)
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args()
    doc = json.loads(args.results.read_text())
    rows = doc["results"]["quality_vs_size"]
    m = np.array([r["m"] for r in rows], dtype=float)
    stats = {k: np.array([r["ratio"][k] for r in rows]) for k in ("median", "p90", "max")}
    slope, intercept = np.polyfit(np.log(m), np.log(stats["median"] - 1.0), 1)
    grid = np.geomspace(m[0], EXTRAPOLATE_TO, 100)
    fit = 1.0 + np.exp(intercept) * grid**slope
    fig, ax = plt.subplots(figsize=(6.4, 4.0), constrained_layout=True)
    for key, style in (("max", "v:"), ("p90", "s--"), ("median", "o-")):
        ax.plot(m, stats[key] - 1.0, style, label=f"{key} (measured)")
    ax.plot(grid, fit - 1.0, "k--", lw=1, label=f"median, fit c M^{slope:.2f} (not measured)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("designs in the library, M")
    ax.set_ylabel("f / f* - 1 (f*: 8-start solver), 400 test q0")
    commit = (doc.get("commit") or "?")[:7]
    ax.set_title(f"UR5e, best of 8 nearest designs, safety defaults (commit {commit})", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    tmp = args.out.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(args.out)  # atomic: a reader never sees half a figure
    print(f"wrote {args.out}: fit at M = {EXTRAPOLATE_TO}: f/f* median {fit[-1]:.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
