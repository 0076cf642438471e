#!/usr/bin/env bash
# Which pixel estimate Ĩ EARS should use (BENCHMARKS.md, "Learned termination: a non-local-
# means pixel estimate"): on the three interiors of learned_study.sh, the classic rules against
# EARS and EARS:rr with the 5×5 box filter of the image so far (`estimate=blur`), with the
# variance-guided non-local-means filter (`estimate=nlm`), and EARS with an oracle, a converged
# render of the scene (`estimate=FILE.exr`, rendered with another seed than the study's
# reference). Training and the filters are included in each strategy's time.
# Usage: bench/learned_estimate.sh [SECONDS_PER_RUN] [RUNS] [ORACLE_SPP]   (~17 min at 20 s, 2 runs)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=bench/learned_lib.sh
. bench/learned_lib.sh
t=${1:-20}; runs=${2:-2}; ospp=${3:-1024}
cargo build --release --quiet
r=target/release/roulette
out=target/learned-estimate
mkdir -p "$out"
study() { # NAME FILE DEFINE REFERENCE_SPP
    local name=$1 file=$2 define=$3 rspp=$4 oracle="$out/$1-oracle.exr"
    # shellcheck disable=SC2086
    [ -e "$oracle" ] || "$r" render "$file" $define --spp "$ospp" --seed 1000 -o "$oracle" --quiet
    local list="rr:mitsuba;rr:throughput;rr:albedo;ears;ears,estimate=nlm;ears,estimate=$oracle;ears:rr;ears:rr,estimate=nlm"
    # shellcheck disable=SC2086
    "$r" study "$file" $define --strategies "$list" --time "$t" --runs "$runs" --reference-spp "$rspp" \
        --out "$out/$name" --quiet
    summary "$out/$name"
}
study veach-ajar "$(prep bitterli-veach-ajar/scene.xml 160)" "-D integrator=path" 4096
study living-room "$(prep bitterli-living-room/scene.xml 128)" "-D method=path" 2048
study staircase "$(prep bitterli-staircase2/scene.xml 128)" "-D integrator=volpath" 2048
