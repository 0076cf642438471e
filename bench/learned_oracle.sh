#!/usr/bin/env bash
# What the pixel estimate costs EARS (BENCHMARKS.md, "Learned termination: a perfect pixel
# estimate"): on the three interiors of learned_study.sh, the classic rules against EARS
# with its own estimate (the 5×5 blur of the image so far) and with an oracle, a converged
# render of the scene (`estimate=FILE.exr`; rendered with another seed than the study's
# reference, so that the two are independent). Training is included in each strategy's time.
# Usage: bench/learned_oracle.sh [SECONDS_PER_RUN] [RUNS] [ORACLE_SPP]   (~25 min at 20 s, 2 runs)
# LIST='a;b;…' replaces the strategies (ORACLE in it stands for the scene's oracle image),
# OUT=DIR the output folder (default target/learned-oracle); bench/learned_estimate.sh uses both.
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=bench/learned_lib.sh
. bench/learned_lib.sh
t=${1:-20}; runs=${2:-2}; ospp=${3:-1024}
cargo build --release --quiet
r=target/release/roulette
out=${OUT:-target/learned-oracle}
strategies=${LIST:-'rr:mitsuba;rr:throughput;rr:albedo;ears:rr;ears;ears:rr,estimate=ORACLE;ears,estimate=ORACLE'}
mkdir -p "$out"
study() { # NAME FILE DEFINE REFERENCE_SPP
    local name=$1 file=$2 define=$3 rspp=$4 oracle="$out/$1-oracle.exr"
    [ -e "$oracle" ] || "$r" render "$file" $define --spp "$ospp" --seed 1000 -o "$oracle" --quiet
    local list=${strategies//ORACLE/$oracle}
    # shellcheck disable=SC2086
    "$r" study "$file" $define --strategies "$list" --time "$t" --runs "$runs" --reference-spp "$rspp" \
        --out "$out/$name" --quiet
    summary "$out/$name"
}
study veach-ajar "$(prep bitterli-veach-ajar/scene.xml 160)" "-D integrator=path" 4096
study living-room "$(prep bitterli-living-room/scene.xml 128)" "-D method=path" 2048
study staircase "$(prep bitterli-staircase2/scene.xml 128)" "-D integrator=volpath" 2048
