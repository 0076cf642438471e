#!/usr/bin/env bash
# Learned termination on the built-in rooms (BENCHMARKS.md, "Learned termination on the
# built-in rooms with training for 40%, and EARS's image factor probed").
# Usage: bench/learned_rooms.sh [rooms|fscale|primary|spread|all]
#   rooms:  the white room, the dark room and glass at 96×96, 30 s × 2 runs in rounds: the
#           best classic rule of each, rr:mitsuba, adrrs, ears (trains 40%, the default) and
#           ears,train=100% (the paper's schedule); references of 4096 spp (≈ 16 min in all)
#   fscale: EARS with its image factor F = √(C/V) scaled by 0.67 and 1.5 against the
#           default, with rr:throughput, in one study on the dark room (≈ 4 min)
#   primary: ears against ears:nosplit-primary (no splitting of camera rays) and ears:rr on
#           the three rooms, with each one's best classic rule (≈ 12 min)
#   spread: ears with the copies' spread in its splitting form (var=copies), and deciding at
#           hits as the paper does (at=hit) with the bin's variance and with the copies'
#           spread, against ears and each room's best classic rule (≈ 15 min)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=bench/learned_lib.sh
. bench/learned_lib.sh
cargo build --release --quiet
r=target/release/roulette
what=${1:-all}
room() { # NAME STRATEGIES OUT
    "$r" study "builtin:$1" -D res=96 --strategies "$2" --time 30 --runs 2 --reference-spp 4096 --out "$3/$1" --quiet
}
if [ "$what" = rooms ] || [ "$what" = all ]; then
    learned='rr:mitsuba;adrrs;ears;ears,train=100%'
    room dark-room "rr:throughput;$learned" target/rooms40
    room glass "rr:albedo;$learned" target/rooms40
    room white-room "rr:albedo;$learned" target/rooms40
fi
if [ "$what" = fscale ] || [ "$what" = all ]; then
    room dark-room 'rr:throughput;ears;ears,f-scale=0.67;ears,f-scale=1.5' target/learned-fscale
fi
if [ "$what" = primary ] || [ "$what" = all ]; then
    v='ears;ears:nosplit-primary;ears:rr'
    room dark-room "rr:throughput;$v" target/learned-primary
    room glass "rr:albedo;$v" target/learned-primary
    room white-room "rr:albedo;$v" target/learned-primary
fi
if [ "$what" = spread ] || [ "$what" = all ]; then
    v='ears;ears,var=copies;ears,at=hit;ears,at=hit,var=copies'
    room dark-room "rr:throughput;$v" target/learned-spread
    room glass "rr:albedo;$v" target/learned-spread
    room white-room "rr:albedo;$v" target/learned-spread
fi
for d in target/rooms40/* target/learned-fscale/* target/learned-primary/* target/learned-spread/*; do
    [ -f "$d/metrics.json" ] && summary "$d"
done
