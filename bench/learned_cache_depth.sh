#!/usr/bin/env bash
# The cache's resolution and the path depth as causes of EARS's smaller gain, and the
# staircase with the study's rounds (BENCHMARKS.md, "The living room at 60 s × 4 runs again,
# build options, …"). Needs the references of `bench/learned_study.sh 60 4` with
# OUT=target/learned-studies-60x4 (REFS=DIR names another folder holding them).
# Usage: bench/learned_cache_depth.sh [why|fine|rounds|all]   (why ≈ 17 min, fine ≈ 20, rounds ≈ 7)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=bench/learned_lib.sh
. bench/learned_lib.sh
interiors
what=${1:-all}
fine='ears,split-at=5000,valid-at=10000'
coarse='ears,split-at=80000,valid-at=160000'
if [ "$what" = why ] || [ "$what" = all ]; then
    "$r" study "$aj" -D integrator=path --strategies "rr:albedo;ears;$fine;$coarse" --time 30 --runs 2 \
        --reference "$refs/veach-ajar/reference.exr" --out target/learned-why2/ajar-cache --quiet
    "$r" study "$lv" -D method=path --strategies "rr:throughput;ears;$fine;$coarse" --time 30 --runs 2 \
        --reference "$refs/living-room/reference.exr" --out target/learned-why2/living-cache --quiet
    "$r" study "$aj" -D integrator=path -D max_depth=-1 --strategies 'rr:mitsuba;rr:throughput;rr:albedo;adrrs;ears' \
        --time 30 --runs 2 --reference-spp 1024 --out target/learned-why2/ajar-unbounded --quiet
fi
if [ "$what" = fine ] || [ "$what" = all ]; then
    "$r" study "$aj" -D integrator=path --strategies "rr:albedo;ears;$fine" --time 60 --runs 2 \
        --reference "$refs/veach-ajar/reference.exr" --out target/learned-fine/veach-ajar --quiet
    "$r" study "$lv" -D method=path --strategies "rr:throughput;ears;$fine" --time 60 --runs 2 \
        --reference "$refs/living-room/reference.exr" --out target/learned-fine/living-room --quiet
    "$r" study "$st" -D integrator=volpath --strategies "rr:mitsuba;ears;$fine" --time 60 --runs 2 \
        --reference "$refs/staircase/reference.exr" --out target/learned-fine/staircase --quiet
fi
if [ "$what" = rounds ] || [ "$what" = all ]; then
    "$r" study "$st" -D integrator=volpath --strategies 'rr:mitsuba;rr:throughput;ears' --time 60 --runs 2 \
        --reference "$refs/staircase/reference.exr" --out target/learned-rounds/staircase --quiet
fi
for d in target/learned-why2/* target/learned-fine/* target/learned-rounds/*; do
    [ -f "$d/metrics.json" ] && summary "$d"
done
