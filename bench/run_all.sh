#!/usr/bin/env bash
# Reproduce every table of BENCHMARKS.md on this machine, one benchmark after the other (they
# time things: never run them in parallel). Needs the paper's data set first:
#   excite dataset --robot ur5e -n 2000 --seed 0 --out data/ur5e-2000-seed0.sqlite
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p bench/results
python bench/bench_regressor.py --json bench/results/bench_regressor.json
python bench/bench_design.py --json bench/results/bench_design.json
python bench/bench_dataset.py --n 300 --repeats 3 --full --json bench/results/bench_dataset.json
python bench/bench_online.py --json bench/results/bench_online.json
python bench/bench_estimation.py --json bench/results/bench_estimation.json
