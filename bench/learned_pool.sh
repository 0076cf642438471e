#!/usr/bin/env bash
# Learned termination on a caustic interior (BENCHMARKS.md, "A pool"): scenes/pool.xml, the
# room with its lower fifth under a wavy water surface, so that the tiles' direct light is
# a caustic (the class of the EARS paper's "Pool", where its gains are largest). The issue's
# protocol: the classic rules, ADRRS and EARS at equal time, training in each strategy's
# time, against a reference the study renders with rr:mitsuba.
# Usage: bench/learned_pool.sh [SECONDS_PER_RUN] [RUNS] [RES] [REFERENCE_SPP]
#   (defaults 60 4 96 4096: about 26 minutes on 2 cores)
# BIN=PATH uses that binary instead of building target/release/roulette; OUT=DIR the output
# folder (default target/pool-study); LIST='a;b;…' replaces the strategies.
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=bench/learned_lib.sh
. bench/learned_lib.sh
t=${1:-60}; runs=${2:-4}; res=${3:-96}; ref_spp=${4:-4096}
if [ -n "${BIN:-}" ]; then r=$BIN; else
    cargo build --release --quiet
    r=target/release/roulette
fi
list=${LIST:-'rr:mitsuba;rr:throughput;rr:albedo;adrrs;ears'}
out=${OUT:-target/pool-study}
"$r" study scenes/pool.xml -D res="$res" --strategies "$list" --time "$t" --runs "$runs" \
    --reference-spp "$ref_spp" --out "$out" --quiet
summary "$out"
