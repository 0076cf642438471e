#!/usr/bin/env bash
# The Sobol sampler against the independent one under every classic termination rule
# (BENCHMARKS.md, "Sobol against independent samples"): one equal-samples study per scene,
# each rule twice (RULE/independent, RULE/sobol), so both are measured in the same run on
# the same reference. Built-in scenes at 128² / 96², Veach's door at 160×90 from a shrunk
# copy (reference/compare_real_scenes.py's prepare()); references rendered with 4096 spp
# (cached). Usage: bench/sampler_study.sh [SPP] [RUNS]   (about 25 minutes at 64 spp, 4 runs)
set -euo pipefail
cd "$(dirname "$0")/.."
spp=${1:-64}; runs=${2:-4}
cargo build --release --quiet
r=target/release/roulette
rules='cutoff:5 rr:constant:0.5 rr:albedo rr:throughput rr:mitsuba rr:cycles split:4+rr:mitsuba'
list() {
    local l=""
    for rule in $rules "$@"; do l="$l;$rule/independent;$rule/sobol"; done
    echo "${l#;}"
}
out=target/sampler-studies
mkdir -p "$out"
summary() {
    python3 - "$1" <<'PY'
import json, sys
d = json.load(open(sys.argv[1] + "/metrics.json"))
by = {s["name"]: s for s in d["strategies"]}
print(f"{d['scene']} ({d['width']}×{d['height']}, {d['mode']}, {d['runs']} runs, reference {d['reference']})")
print("  | rule | relMSE independent | relMSE sobol | relMSE ratio | variance ratio | time ratio | efficiency ratio |")
print("  |---|---|---|---|---|---|---|")
for name, s in by.items():
    if not name.endswith("/independent"):
        continue
    rule = name[: -len("/independent")]
    t = by[rule + "/sobol"]
    a, b = s["metrics"], t["metrics"]
    print(f"  | `{rule}` | {a['rel_mse']:.3e} | {b['rel_mse']:.3e} | {b['rel_mse'] / a['rel_mse']:.2f} | "
          f"{b['rel_variance'] / a['rel_variance']:.2f} | {t['seconds'] / s['seconds']:.2f} | "
          f"{t['efficiency'] / s['efficiency']:.2f} |")
PY
}
study() {  # NAME SCENE [ARGS…]
    local name=$1 scene=$2; shift 2
    "$r" study "$scene" "$@" --strategies "$(list ${EXTRA_RULES:-})" --spp "$spp" --runs "$runs" \
        --reference-spp 4096 --out "$out/$name" --quiet
    summary "$out/$name"
}
study cornell-box builtin:cornell-box -D res=128
study white-room builtin:white-room -D res=96
EXTRA_RULES='rr:mitsuba/split:2' study glass builtin:glass -D res=96
ajar=$(python3 -c "import sys; sys.path.insert(0, 'reference'); import compare_real_scenes as c; print(c.prepare('bitterli-veach-ajar/scene.xml', 160, always_copy=True)[0])")
study veach-ajar "$ajar" -D integrator=path
