#!/usr/bin/env bash
# Renders the pictures and the furnace table of docs/path-termination.md with roulette.
# Usage: docs/make-figures.sh [SPP]   (from the repository root; about 3 minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
spp=${1:-128}
cargo build --release --quiet
r=target/release/roulette
mkdir -p docs/img
for t in cutoff:1 cutoff:2 cutoff:3 cutoff:5 cutoff:10 rr:mitsuba; do
    name=$(echo "$t" | tr ':' '-')
    "$r" render builtin:cornell-box -D spp="$spp" --termination "$t" --quiet -o "docs/img/cornell-$name.png" 2>&1 |
        grep -E "image mean" | sed "s/^/$t: /"
done
echo
echo "| ρ | strategy | mean ± SE | exact | rays/sample | mean path length |"
echo "|---|---|---|---|---|---|"
for rho in 0.5 0.8 0.95; do
    exact=$(python3 -c "print(f'{1/(1-$rho):.4f}')")
    for t in cutoff:5 rr:constant:0.9 rr:albedo rr:throughput rr:mitsuba rr:cycles "split:4+rr:albedo"; do
        out=$("$r" render scenes/furnace.xml -D rho="$rho" -D spp=1024 --termination "$t" --quiet -o /tmp/roulette-furnace.exr 2>&1)
        mean=$(echo "$out" | sed -n 's/.*image mean (linear RGB): \([0-9.]*\) .*standard error \([0-9.e+-]*\) .*/\1 ± \2/p')
        rps=$(echo "$out" | sed -n 's/.*, \([0-9.]*\) rays\/sample.*/\1/p')
        mpl=$(echo "$out" | sed -n 's/.*mean path length \([0-9.]*\).*/\1/p')
        echo "| $rho | \`$t\` | $mean | $exact | $rps | $mpl |"
    done
done
