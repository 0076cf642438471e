#!/usr/bin/env bash
# Which pixel estimate Ĩ EARS should use (BENCHMARKS.md, "Learned termination: a non-local-
# means pixel estimate"): bench/learned_oracle.sh's studies (the three interiors, the classic
# rules, training and filtering in each strategy's time) with EARS and EARS:rr under the 5×5
# box filter of the image so far (`estimate=blur`) and the variance-guided non-local-means
# filter (`estimate=nlm`, the default), and EARS with the oracle (a converged render).
# Usage: bench/learned_estimate.sh [SECONDS_PER_RUN] [RUNS] [ORACLE_SPP]   (~17 min at 20 s, 2 runs)
set -euo pipefail
cd "$(dirname "$0")/.."
LIST='rr:mitsuba;rr:throughput;rr:albedo;ears,estimate=blur;ears,estimate=nlm;ears,estimate=ORACLE;ears:rr,estimate=blur;ears:rr,estimate=nlm' \
    OUT=target/learned-estimate exec bash bench/learned_oracle.sh "$@"
