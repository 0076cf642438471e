#!/usr/bin/env bash
# What the path statistics cost: renders each scene with the normal build and with the
# `no-path-stats` build (which turns off the counting of how paths end, the length histogram,
# roulette weights and splits), alternating A, B, A, B, ... and reports samples/s of each and
# their ratio (median over the repetitions). Usage: bench/stats_overhead.sh [REPS]
set -euo pipefail
cd "$(dirname "$0")/.."
reps=${1:-5}
cargo build --release --quiet
cargo build --release --quiet --features no-path-stats --target-dir target/nostats
a=target/release/roulette
b=target/nostats/release/roulette
rate() { "$1" render "${@:2}" --quiet -o /tmp/stats_overhead.exr 2>&1 | sed -n 's/.*, \([0-9.]*\) M samples\/s.*/\1/p'; }
median() { sort -g | awk '{v[NR]=$1} END {print (NR%2 ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2)}'; }
printf '%-44s %12s %12s %8s\n' scene "with stats" "without" ratio
for args in "builtin:cornell-box --spp 64" "builtin:white-room --spp 16" "builtin:furnace -D res=128 --spp 16 --termination rr:albedo"; do
    ra=(); rb=()
    for _ in $(seq "$reps"); do
        # shellcheck disable=SC2086
        ra+=("$(rate $a $args)"); rb+=("$(rate $b $args)")
    done
    ma=$(printf '%s\n' "${ra[@]}" | median); mb=$(printf '%s\n' "${rb[@]}" | median)
    printf '%-44s %12s %12s %8.3f\n' "$args" "$ma" "$mb" "$(echo "$ma / $mb" | bc -l)"
done
