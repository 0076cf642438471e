#!/usr/bin/env bash
# Learned termination on the deterministic spp schedule (`--spp N`, which starts with 1-spp
# iterations) on Veach's door (160×90, as docs/make-learned.sh shrinks it), against the
# 16384-spp reference docs/make-learned.sh leaves in target/learned-ajar (or REF=FILE.exr):
# per strategy and N, the render's time, its relMSE and 1/(relMSE × time).
# Usage: bench/learned_spp.sh [N ...]   (default 256 1024; BIN=PATH: another roulette binary)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=bench/learned_lib.sh
. bench/learned_lib.sh
if [ -n "${BIN:-}" ]; then r=$BIN; else
    cargo build --release --quiet
    r=target/release/roulette
fi
ref=${REF:-target/learned-ajar/reference.exr}
[ -f "$ref" ] || { echo "no reference $ref: run docs/make-learned.sh first, or give REF=" >&2; exit 1; }
ajar=$(prep bitterli-veach-ajar/scene.xml 160)
tmp=$(mktemp -d)
[ $# -gt 0 ] || set -- 256 1024
for n in "$@"; do
    for t in ${LIST:-rr:albedo adrrs ears}; do
        "$r" render "$ajar" -D integrator=path --termination "$t" --spp "$n" -o "$tmp/img.exr" --stats "$tmp/s.json" \
            >/dev/null 2>&1
        secs=$(python3 -c "import json; print(json.load(open('$tmp/s.json'))['seconds'])")
        rel=$(target/release/roulette diff "$tmp/img.exr" "$ref" 2>/dev/null | awk '/^relMSE/ {print $5}')
        python3 -c "print(f'{\"$t\":12s} {$n:6d} spp {$secs:8.2f} s  relMSE {$rel:.4g}  1/(relMSE·s) {1 / ($rel * $secs):.4g}')"
    done
done
rm -rf "$tmp"
