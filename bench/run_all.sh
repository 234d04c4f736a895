#!/usr/bin/env bash
# Rerun every benchmark of BENCHMARKS.md on this machine, one after the other (they time things:
# never run them in parallel), then regenerate its tables and the README's from the results.
#
#   bench/run_all.sh                         on a clean commit: bench/results/*.json, then
#                                            BENCHMARKS.md and README.md (about two hours on 2 cores)
#   bench/run_all.sh --quick --allow-dirty   a check that everything runs: small sizes,
#                                            bench/results/*.dev.json, tables into a temporary copy
#
# The data sets the benchmarks need are made first (an interrupted one is resumed): for the
# online and estimation ones the paper's M = 2000 in Q = [-pi/4, pi/4]^6 (200 with --quick); for
# the full-range one the shipped model's two (4000 designs over the joint range and 600 in Q, per
# joint, criterion friction, src/excite/learning/data/README.md; 120 and 60 with --quick), and
# their polished copies (excite dataset polish).
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
for arg in "$@"; do [[ $arg == --quick ]] && quick=1; done
n=$((quick ? 200 : 2000))
data=data/ur5e-$n-seed0.sqlite
excite dataset --robot ur5e -n "$n" --seed 0 --region paper --out "$data"
full=$((quick ? 120 : 4000)) in_q=$((quick ? 60 : 600))
identify=(--seed 0 --per-joint --criterion friction --starts 2)
full_data=data/ur5e-safe-pj-friction-full-$full-seed0.sqlite
in_q_data=data/ur5e-safe-pj-friction-$in_q-seed0.sqlite
((quick)) || full_data=data/ur5e-safe-pj-friction-full-seed0.sqlite
excite dataset --robot ur5e -n "$full" "${identify[@]}" --out "$full_data"
excite dataset --robot ur5e -n "$in_q" --region paper "${identify[@]}" --out "$in_q_data"
for set in "$full_data" "$in_q_data"; do  # the shipped model's: each design polished
    excite dataset polish "$set" --out "${set%.sqlite}-polished.sqlite"
done
for name in regressor design safety excitation coal dataset online estimation identification logs fullrange latency; do
    extra=()
    [[ $name == online || $name == estimation ]] && extra=(--data "$data")
    [[ $name == fullrange ]] && extra=(--data "$full_data" --in-q "$in_q_data")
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
