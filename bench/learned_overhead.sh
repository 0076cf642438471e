#!/usr/bin/env bash
# What the learned driver costs beyond its decisions: the same classic rule rendered plainly
# and through the learned driver (`ears,pretrain=1000000`: every iteration is a pretraining
# one, so the records, their reduction per tile, the cache builds, image statistics and
# estimates all run, but every factor is the classic rule's), alternating A, B, A, B, …;
# prints the median seconds of each and their ratio. Usage: bench/learned_overhead.sh [REPS]
# (ROULETTE=BINARY times that binary instead of building this tree's; SCENES='a;b' replaces
# the scenes, each a scene with its options.)
set -euo pipefail
cd "$(dirname "$0")/.."
reps=${1:-5}
if [ -z "${ROULETTE:-}" ]; then cargo build --release --quiet; fi
r=${ROULETTE:-target/release/roulette}
scenes=("builtin:cornell-box -D res=128 --spp 128" "builtin:white-room -D res=128 --spp 32")
if [ -n "${SCENES:-}" ]; then IFS=';' read -r -a scenes <<<"$SCENES"; fi
for sc in "${scenes[@]}"; do
    a=(); b=()
    for ((i = 0; i < reps; i++)); do
        # shellcheck disable=SC2086
        a+=("$($r render $sc --quiet -o /tmp/lo-$$.exr 2>&1 | awk '/^  time/ {print $2}')")
        # shellcheck disable=SC2086
        b+=("$($r render $sc --termination ears,pretrain=1000000 --quiet -o /tmp/lo-$$.exr 2>&1 | awk '/^  time/ {print $2}')")
    done
    python3 - "$sc" "${a[*]}" "${b[*]}" <<'PY'
import statistics, sys
sc, a, b = sys.argv[1], [float(x) for x in sys.argv[2].split()], [float(x) for x in sys.argv[3].split()]
print(f"{sc:45s} plain {statistics.median(a):.3f} s  learned driver {statistics.median(b):.3f} s  "
      f"ratio {statistics.median(b) / statistics.median(a):.3f}")
PY
done
rm -f /tmp/lo-$$.exr
