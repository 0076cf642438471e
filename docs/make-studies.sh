#!/usr/bin/env bash
# Runs the studies of docs/path-termination.md ("Studies") and BENCHMARKS.md with roulette
# and copies their plots and images into docs/img/study-<scene>/. The full pages stay in
# target/studies/<scene>/index.html. Usage: docs/make-studies.sh [SECONDS_PER_RUN]
# (from the repository root; about 12 minutes on 2 cores with the default 2 s per run).
set -euo pipefail
cd "$(dirname "$0")/.."
t=${1:-2}
cargo build --release --quiet
r=target/release/roulette
rooms='cutoff:5;cutoff:20;rr:constant:0.9;rr:albedo;rr:throughput;rr:mitsuba;rr:cycles;split:4+rr:albedo'
study() {
    local name=$1; shift
    "$r" study "builtin:$name" -D res=64 --runs 4 --time "$t" --out "target/studies/$name" --quiet "$@"
    mkdir -p "docs/img/study-$name"
    rm -f "docs/img/study-$name"/*
    cp "target/studies/$name"/*.svg "target/studies/$name"/*.png "target/studies/$name/metrics.csv" "docs/img/study-$name/"
}
study white-room --strategies "$rooms" --reference-spp 4096
study dark-room --strategies "$rooms" --reference-spp 4096
study cornell-box --strategies 'cutoff:3;cutoff:10;rr:albedo;rr:throughput;rr:mitsuba;rr:cycles' --reference-spp 4096
study glass --strategies 'cutoff:5;rr:mitsuba;rr:mitsuba/split:2;rr:mitsuba/split:8;rr:albedo;rr:albedo/split:2' \
    --reference-spp 4096
study furnace --strategies 'cutoff:3;cutoff:10;rr:constant:0.9;rr:albedo;rr:throughput;rr:mitsuba;rr:cycles' \
    --reference-spp 4096 -D rho=0.8
