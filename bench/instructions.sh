#!/usr/bin/env bash
# Instructions executed (valgrind's callgrind, one thread): a deterministic measure of work
# for A/B comparisons on a machine whose timings are noisy (±10–25% here). Instructions are
# not time (cache misses and vector width count differently), so confirm a large change in
# time with bench/ab.sh. Each case is a small render (valgrind runs ~50× slower).
# Usage: bench/instructions.sh OLD NEW    (SCENES='a;b' replaces the cases, each a scene
# with its options)
set -euo pipefail
OLD=$1; NEW=$2
command -v valgrind >/dev/null || { echo "bench/instructions.sh: needs valgrind (apt-get install valgrind)" >&2; exit 1; }
cases=("builtin:cornell-box -D res=64 --spp 32 --termination rr:mitsuba"
       "builtin:cornell-box -D res=64 --spp 32 --termination ears,pretrain=1000000"
       "builtin:cornell-box -D res=64 --spp 32 --termination ears")
if [ -n "${SCENES:-}" ]; then IFS=';' read -r -a cases <<<"$SCENES"; fi
ir() {
    # shellcheck disable=SC2086
    valgrind --tool=callgrind --callgrind-out-file=/dev/null "$1" render $2 --threads 1 --quiet -o /tmp/instr-$$.exr 2>&1 |
        awk '/Collected/ {print $4}'
}
for c in "${cases[@]}"; do
    a=$(ir "$OLD" "$c"); b=$(ir "$NEW" "$c")
    python3 -c "import sys; a, b = int(sys.argv[2]), int(sys.argv[3]); print(f'{sys.argv[1]:70s} old {a/1e6:9.1f} M  new {b/1e6:9.1f} M  new/old {b/a:.3f}')" "$c" "$a" "$b"
done
rm -f /tmp/instr-$$.exr
