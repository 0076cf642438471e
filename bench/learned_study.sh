#!/usr/bin/env bash
# Learned termination at equal time (BENCHMARKS.md, "Learned termination at equal time"):
# a study per scene of the classic rules against ADRRS and EARS, training included in each
# strategy's time. Built-in rooms at 96², references rendered (4096 spp, cached); the two
# interiors of ../shared/scenes/real that load (Veach's door, Bitterli's living room) at
# 160×90 and 128×72 from shrunk copies (reference/compare_real_scenes.py's prepare()),
# against references given as files (REF_AJAR, REF_LIVING: EXRs with variance channels,
# rendered by roulette with rr:mitsuba; without them the study renders its own).
# Usage: bench/learned_study.sh [SECONDS_PER_RUN] [RUNS]   (about 40 minutes at 20 s, 2 runs)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=bench/learned_lib.sh
. bench/learned_lib.sh
t=${1:-20}; runs=${2:-2}
# SKIP_ROOMS=1 runs the interiors only; ONLY_STAIRCASE=1 (with SKIP_ROOMS=1) the staircase only;
# SKIP_INTERIORS=1 the rooms only; LIST='a;b;…' replaces the strategies, OUT=DIR the output
# folder (default target/learned-studies); BIN=PATH a roulette binary to use instead of building
# target/release/roulette (so that a rebuild during the study does not change the binary).
if [ -n "${BIN:-}" ]; then r=$BIN; else
    cargo build --release --quiet
    r=target/release/roulette
fi
list=${LIST:-'rr:mitsuba;rr:throughput;rr:albedo;adrrs;ears:rr;ears;ears,estimate=blur'}
out=${OUT:-target/learned-studies}
mkdir -p "$out"
for room in $([ -n "${SKIP_ROOMS:-}" ] || echo white-room dark-room glass); do
    "$r" study "builtin:$room" -D res=96 --strategies "$list" --time "$t" --runs "$runs" --reference-spp 4096 \
        --out "$out/$room" --quiet
    summary "$out/$room"
done
[ -z "${SKIP_INTERIORS:-}" ] || exit 0
if [ -n "${ONLY_STAIRCASE:-}" ]; then ajar=""; fi
if [ -z "${ONLY_STAIRCASE:-}" ]; then
ajar=$(prep bitterli-veach-ajar/scene.xml 160)
# shellcheck disable=SC2046
"$r" study "$ajar" -D integrator=path --strategies "$list" --time "$t" --runs "$runs" \
    $(if [ -n "${REF_AJAR:-}" ]; then echo --reference "$REF_AJAR"; else echo --reference-spp 4096; fi) \
    --out "$out/veach-ajar" --quiet
summary "$out/veach-ajar"
living=$(prep bitterli-living-room/scene.xml 128)
# shellcheck disable=SC2046
"$r" study "$living" -D method=path --strategies "$list" --time "$t" --runs "$runs" \
    $(if [ -n "${REF_LIVING:-}" ]; then echo --reference "$REF_LIVING"; else echo --reference-spp 2048; fi) \
    --out "$out/living-room" --quiet
summary "$out/living-room"
fi
# Bitterli's staircase under volpath (its principled floor, its absorbing glass) at 128².
stairs=$(prep bitterli-staircase2/scene.xml 128)
# shellcheck disable=SC2046
"$r" study "$stairs" -D integrator=volpath --strategies "$list" --time "$t" --runs "$runs" \
    $(if [ -n "${REF_STAIRS:-}" ]; then echo --reference "$REF_STAIRS"; else echo --reference-spp 2048; fi) \
    --out "$out/staircase" --quiet
summary "$out/staircase"
