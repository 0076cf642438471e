#!/usr/bin/env bash
# How long a learned render should train (BENCHMARKS.md, "Learned termination: training for
# 40% of the budget"). Needs the references of `bench/learned_study.sh 60 4` with
# OUT=target/learned-studies-60x4 (REFS=DIR names another folder holding them).
# Usage: bench/learned_train.sh [explore|protocol|decay|decay-ab|primary|spread|all]
#   explore:  ears trained for 12 and 16 iterations against every iteration (the paper's),
#             60 s × 2 runs per interior (≈ 8 min each; run before 40% became the default,
#             when plain `ears` trained every iteration: now write `ears,train=100%` for it)
#   protocol: the best classic rule of each interior, adrrs, ears (the default, 40%) and
#             ears,train=100%, 60 s × 4 runs (≈ 16 min each)
#   decay:    the cache forgetting half its statistics at each build (decay=0.5), with the
#             default share and with every iteration training, 60 s × 2 runs (≈ 6 min each)
#   decay-ab: ears against ears,decay=0.5 in one study on Veach's door, 60 s × 2 runs
#   primary:  ears against ears:nosplit-primary (no splitting of camera rays), 60 s × 2 runs
#             (≈ 6 min each)
#   spread:   ears against ears,var=copies (the copies' spread in the splitting form) and
#             ears,at=hit,var=copies (decisions at hits, as the paper), 60 s × 2 runs
#             (≈ 8 min each)
#   (BENCHMARKS ran decay and decay-ab with REFS=target/learned-train-60x4, the protocol's
#   references)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=bench/learned_lib.sh
. bench/learned_lib.sh
interiors
what=${1:-all}
study() { # NAME SCENE FLAG BEST STRATEGIES RUNS OUT REFERENCE_SPP
    local ref=(--reference-spp "$8")
    [ -f "$refs/$1/reference.exr" ] && ref=(--reference "$refs/$1/reference.exr")
    # shellcheck disable=SC2086
    "$r" study "$2" $3 --strategies "$4;$5" --time 60 --runs "$6" "${ref[@]}" --out "$7/$1" --quiet
}
if [ "$what" = explore ] || [ "$what" = all ]; then
    s='ears,train=100%;ears,train=12;ears,train=16'
    study staircase "$st" "-D integrator=volpath" rr:mitsuba "$s" 2 target/learned-train 2048
    study veach-ajar "$aj" "-D integrator=path" rr:albedo "$s" 2 target/learned-train 4096
    study living-room "$lv" "-D method=path" rr:throughput "$s" 2 target/learned-train 2048
fi
if [ "$what" = protocol ] || [ "$what" = all ]; then
    s='adrrs;ears;ears,train=100%'
    study staircase "$st" "-D integrator=volpath" rr:mitsuba "$s" 4 target/learned-train-60x4 2048
    study veach-ajar "$aj" "-D integrator=path" rr:albedo "$s" 4 target/learned-train-60x4 4096
    study living-room "$lv" "-D method=path" rr:throughput "$s" 4 target/learned-train-60x4 2048
fi
if [ "$what" = decay ] || [ "$what" = all ]; then
    s='ears,decay=0.5;ears,train=100%,decay=0.5'
    study staircase "$st" "-D integrator=volpath" rr:mitsuba "$s" 2 target/learned-decay 2048
    study veach-ajar "$aj" "-D integrator=path" rr:albedo "$s" 2 target/learned-decay 4096
    study living-room "$lv" "-D method=path" rr:throughput "$s" 2 target/learned-decay 2048
fi
if [ "$what" = decay-ab ] || [ "$what" = all ]; then
    study veach-ajar "$aj" "-D integrator=path" rr:albedo 'ears;ears,decay=0.5' 2 target/learned-decay-ab 4096
fi
if [ "$what" = primary ] || [ "$what" = all ]; then
    s='ears;ears:nosplit-primary'
    study staircase "$st" "-D integrator=volpath" rr:mitsuba "$s" 2 target/learned-primary 2048
    study veach-ajar "$aj" "-D integrator=path" rr:albedo "$s" 2 target/learned-primary 4096
    study living-room "$lv" "-D method=path" rr:throughput "$s" 2 target/learned-primary 2048
fi
if [ "$what" = spread ] || [ "$what" = all ]; then
    s='ears;ears,var=copies;ears,at=hit,var=copies'
    study staircase "$st" "-D integrator=volpath" rr:mitsuba "$s" 2 target/learned-spread 2048
    study veach-ajar "$aj" "-D integrator=path" rr:albedo "$s" 2 target/learned-spread 4096
    study living-room "$lv" "-D method=path" rr:throughput "$s" 2 target/learned-spread 2048
fi
for d in target/learned-train/* target/learned-train-60x4/* target/learned-decay/* target/learned-decay-ab/* target/learned-primary/* target/learned-spread/*; do
    [ -f "$d/metrics.json" ] && summary "$d"
done
