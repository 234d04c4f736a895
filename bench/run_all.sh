#!/usr/bin/env bash
# Rerun every benchmark of BENCHMARKS.md on this machine, one after the other (they time things:
# never run them in parallel), then regenerate its tables and the README's from the results.
#
#   bench/run_all.sh                         on a clean commit: bench/results/*.json, then
#                                            BENCHMARKS.md and README.md (about an hour on 2 cores)
#   bench/run_all.sh --quick --allow-dirty   a check that everything runs: small sizes,
#                                            bench/results/*.dev.json, tables into a temporary copy
#
# The data set the online and estimation benchmarks need is made first (the paper's M = 2000 in
# Q = [-pi/4, pi/4]^6, or 200 with --quick); an interrupted one is resumed.
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
for arg in "$@"; do [[ $arg == --quick ]] && quick=1; done
n=$((quick ? 200 : 2000))
data=data/ur5e-$n-seed0.sqlite
excite dataset --robot ur5e -n "$n" --seed 0 --region paper --out "$data"
for name in regressor design safety coal dataset online estimation identification logs; do
    extra=()
    [[ $name == online || $name == estimation ]] && extra=(--data "$data")
    python "bench/bench_$name.py" "$@" "${extra[@]}"
done
if ((quick)); then
    copy=$(mktemp -d)
    cp BENCHMARKS.md README.md "$copy/"
    python bench/report.py --dev --benchmarks "$copy/BENCHMARKS.md" --readme "$copy/README.md"
    echo "tables from the quick run: $copy/BENCHMARKS.md, $copy/README.md"
else
    python bench/report.py
fi
