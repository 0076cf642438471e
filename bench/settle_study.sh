#!/usr/bin/env bash
# settle=0.05 at the issue's protocol (BENCHMARKS.md, "`settle=0.05` at the issue's
# protocol on the six scenes"): per scene its best classic rule, plain EARS, and EARS and
# ADRRS with settle=0.05, 60 s per run, 4 runs in rounds, against the cached references of
# the earlier 60 s × 4 studies (REF_ROOMS: the rooms', default target/learned-rooms-60x4;
# REF_INTERIORS: the interiors', default target/learned-rr5).
# Usage: BIN=PATH bench/settle_study.sh [SECONDS_PER_RUN] [RUNS] [OUT]
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=bench/learned_lib.sh
. bench/learned_lib.sh
t=${1:-60}; runs=${2:-4}; out=${3:-target/settle-60x4}
r=${BIN:-target/release/roulette}
rooms=${REF_ROOMS:-target/learned-rooms-60x4}
interiors=${REF_INTERIORS:-target/learned-rr5}
mkdir -p "$out"
learned='ears;ears,settle=0.05;adrrs,settle=0.05'
study() { # NAME SCENE BEST REFERENCE ARGS…
    local name=$1 scene=$2 best=$3 ref=$4; shift 4
    "$r" study "$scene" "$@" --strategies "$best;$learned" --time "$t" --runs "$runs" \
        --reference "$ref" --out "$out/$name" --quiet
    summary "$out/$name"
}
study white-room builtin:white-room rr:albedo "$rooms/white-room/reference.exr" -D res=96
study dark-room builtin:dark-room rr:throughput "$rooms/dark-room/reference.exr" -D res=96
study glass builtin:glass rr:albedo "$rooms/glass/reference.exr" -D res=96
study veach-ajar "$(prep bitterli-veach-ajar/scene.xml 160)" rr:albedo "$interiors/veach-ajar/reference.exr" -D integrator=path
study living-room "$(prep bitterli-living-room/scene.xml 128)" rr:albedo "$interiors/living-room/reference.exr" -D method=path
study staircase "$(prep bitterli-staircase2/scene.xml 128)" rr:mitsuba "$interiors/staircase/reference.exr" -D integrator=volpath
