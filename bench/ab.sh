#!/bin/bash
# A/B render time of two roulette binaries, interleaved on the same machine in one run.
# usage: [SCENES='…;…'] bench/ab.sh OLD NEW [REPS]   (prints per-scene min and median seconds and NEW/OLD)
set -euo pipefail
OLD=$1; NEW=$2; REPS=${3:-6}
# SCENES='a;b' replaces the scenes (each a scene with its options).
scenes=("builtin:cornell-box -D res=256 --spp 64" "builtin:white-room -D res=256 --spp 16" "builtin:glass -D res=256 --spp 16")
if [ -n "${SCENES:-}" ]; then IFS=';' read -r -a scenes <<<"$SCENES"; fi
for sc in "${scenes[@]}"; do
    a=(); b=()
    for ((i = 0; i < REPS; i++)); do
        for which in old new; do
            bin=$OLD; [ $which = new ] && bin=$NEW
            # shellcheck disable=SC2086
            t=$($bin render $sc --quiet -o /tmp/ab-$$.exr 2>&1 | awk '/^  time/ {print $2}')
            if [ $which = old ]; then a+=("$t"); else b+=("$t"); fi
        done
    done
    python3 - "$sc" "${a[*]}" "${b[*]}" <<'PY'
import statistics, sys
sc, a, b = sys.argv[1], [float(x) for x in sys.argv[2].split()], [float(x) for x in sys.argv[3].split()]
print(f"{sc:45s} old min {min(a):.3f} med {statistics.median(a):.3f}  new min {min(b):.3f} med {statistics.median(b):.3f}  "
      f"new/old time: min {min(b)/min(a):.3f} med {statistics.median(b)/statistics.median(a):.3f}")
PY
done
rm -f /tmp/ab-$$.exr
