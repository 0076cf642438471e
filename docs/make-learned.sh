#!/usr/bin/env bash
# The pictures of docs/path-termination.md's "Learned termination" (docs/img/learned-ajar):
# Veach's door (../shared/scenes/real/bitterli-veach-ajar, shrunk to 160×90 by
# reference/compare_real_scenes.py's prepare()) at equal time, the best classic rule there
# (rr:albedo) against ADRRS, EARS without splitting and EARS, each with its defaults;
# training is in each strategy's time. The study's images (run 1 of each strategy), the
# learned strategies' maps, the convergence plots and metrics.csv are copied into the docs.
# Usage: docs/make-learned.sh [SECONDS_PER_RUN] [RUNS]   (60 s × 2 runs: about 15 minutes)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=bench/learned_lib.sh
. bench/learned_lib.sh
t=${1:-60}; runs=${2:-2}
if [ -n "${BIN:-}" ]; then r=$BIN; else
    cargo build --release --quiet
    r=target/release/roulette
fi
out=${OUT:-target/learned-ajar}
ajar=$(prep bitterli-veach-ajar/scene.xml 160)
"$r" study "$ajar" -D integrator=path --strategies 'rr:albedo;adrrs;ears:rr;ears' --time "$t" --runs "$runs" \
    --reference-spp 16384 --out "$out" --quiet
summary "$out"
img=docs/img/learned-ajar
mkdir -p "$img"
for f in reference.png rr-albedo.png adrrs.png ears-rr.png ears.png adrrs-splitting.png ears-rr-splitting.png \
    ears-splitting.png ears-tree.png convergence-time.svg convergence-spp.svg metrics.csv; do
    cp "$out/$f" "$img/$f"
done
