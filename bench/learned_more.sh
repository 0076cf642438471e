#!/usr/bin/env bash
# The two other interiors of ../shared/scenes/real at equal time (BENCHMARKS.md, "Learned
# termination on the EARS authors' Cornell box and Veach's bidirectional room"): the EARS
# authors' own Cornell box (its light turned to the ceiling: all light is indirect) at 128²,
# and Veach's bidirectional room (a lamp lighting the room off the wall, a glass egg) at 160
# wide with max_depth 40 instead of its 7. References by rr:mitsuba at 2048 spp.
# Usage: bench/learned_more.sh [SECONDS_PER_RUN] [RUNS]   (~12 min at 15 s, 2 runs)
# LIST='a;b;…' replaces the strategies, OUT=DIR the output folder (default target/learned-more).
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=bench/learned_lib.sh
. bench/learned_lib.sh
t=${1:-15}; runs=${2:-2}
cargo build --release --quiet
r=target/release/roulette
out=${OUT:-target/learned-more}
list=${LIST:-'rr:mitsuba;rr:throughput;rr:albedo;ears:rr;ears;adrrs'}
mkdir -p "$out"
a=$(prep ears-cbox/cbox.xml 128)
"$r" study "$a" --strategies "$list" --time "$t" --runs "$runs" --reference-spp 2048 --out "$out/ears-cbox" --quiet
summary "$out/ears-cbox"
b=$(prep bitterli-veach-bidir/scene.xml 160)
"$r" study "$b" -D integrator=path -D max_depth=40 --strategies "$list" --time "$t" --runs "$runs" \
    --reference-spp 2048 --out "$out/veach-bidir" --quiet
summary "$out/veach-bidir"
