#!/usr/bin/env bash
# What a study's bookkeeping costs: for each scene, a plain `roulette render` at N spp against
# a one-strategy, one-run `roulette study` at the same N spp, seed and strategy (alternating,
# REPS times; medians). The study renders in power-of-two passes and measures relMSE after
# each: "study/render" is the study's total wall time per run over the plain render's time,
# and "bookkeeping" the share of render time the study itself reports for its measuring.
# Usage: bench/study_overhead.sh [REPS]
set -euo pipefail
cd "$(dirname "$0")/.."
reps=${1:-5}
cargo build --release --quiet
r=target/release/roulette
tmp=$(mktemp -d)
median() { sort -g | awk '{v[NR]=$1} END {print (NR%2 ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2)}'; }
printf '%-26s %6s %10s %10s %12s %12s\n' scene spp "render s" "study s" "study/render" bookkeeping
for sc in "white-room 256" "dark-room 1024" "cornell-box 256"; do
    set -- $sc
    name=$1; spp=$2
    ra=(); sb=(); bk=()
    for _ in $(seq "$reps"); do
        ra+=("$("$r" render "builtin:$name" -D res=64 --spp "$spp" --seed 1 --quiet -o "$tmp/x.exr" 2>&1 |
            sed -n 's/.*time \([0-9.]*\) s,.*/\1/p')")
        s0=$(date +%s.%N)
        "$r" study "builtin:$name" -D res=64 --spp "$spp" --runs 1 --seed 1 --strategies rr:mitsuba \
            --reference-spp 64 --cache-dir "$tmp/cache" --out "$tmp/study" --quiet 2>/dev/null
        # The study's render time plus its bookkeeping (the reference render is not counted).
        sb+=("$(python3 -c "import json;j=json.load(open('$tmp/study/metrics.json'));s=j['strategies'][0];print(s['render_seconds']+s['bookkeeping_seconds'])")")
        bk+=("$(python3 -c "import json;print(json.load(open('$tmp/study/metrics.json'))['bookkeeping_share'])")")
    done
    ma=$(printf '%s\n' "${ra[@]}" | median); mb=$(printf '%s\n' "${sb[@]}" | median); mk=$(printf '%s\n' "${bk[@]}" | median)
    printf '%-26s %6s %10.3f %10.3f %12.3f %11.2f%%\n' "$name" "$spp" "$ma" "$mb" "$(echo "$mb / $ma" | bc -l)" \
        "$(echo "100 * $mk" | bc -l)"
done
rm -rf "$tmp"
