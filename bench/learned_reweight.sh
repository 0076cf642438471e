#!/usr/bin/env bash
# The learned rules at equal time after the first iteration's reweighting (b9f654d: its
# samples take the second iteration's V), on the four scenes where EARS had been below or at
# the issue's 0.9x floor or behind ADRRS: the dark room, glass, the living room and the
# staircase. Per scene its best classic rule(s) of the earlier 60 s x 4 studies, `adrrs` and
# `ears`, SECONDS per run, RUNS runs in rounds, against a reference the study renders
# (REF_SPP spp of rr:mitsuba, cached under OUT/cache). After each study, from the first run of
# each learned strategy: the first iteration's share of the image's weight as the render gave
# it, and as the code before the fix would have given it (its spp over its own V; the later
# iterations' weights are unchanged by the fix).
# Usage: BIN=PATH bench/learned_reweight.sh [SECONDS_PER_RUN] [RUNS] [OUT] [REF_SPP]
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=bench/learned_lib.sh
. bench/learned_lib.sh
t=${1:-60}; runs=${2:-4}; out=${3:-target/reweight-60x4}; ref_spp=${4:-4096}
r=${BIN:-target/release/roulette}
mkdir -p "$out"
study() { # NAME SCENE BEST ARGS…
    local name=$1 scene=$2 best=$3; shift 3
    "$r" study "$scene" "$@" --strategies "$best;adrrs;ears" --time "$t" --runs "$runs" \
        --reference-spp "$ref_spp" --cache-dir "$out/cache" --out "$out/$name" --quiet
    summary "$out/$name"
    python3 - "$out/$name/metrics.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
for s in d["strategies"]:
    its = (s.get("learned") or {}).get("iterations")
    if not its:
        continue
    w = [i["weight"] for i in its]
    old0 = its[0]["spp"] / max(its[0]["rel_variance_all"], 1e-300)
    rest = sum(w[1:])
    print(f"  {s['name']}: first iteration {its[0]['spp']} spp of {sum(i['spp'] for i in its)}; V own "
          f"{its[0]['rel_variance_all']:.4g}, second's {its[1]['rel_variance_all']:.4g}; share of the "
          f"weight {w[0] / (w[0] + rest):.2%} (before the fix {old0 / (old0 + rest):.2%})")
PY
}
study dark-room builtin:dark-room rr:throughput -D res=96
study glass builtin:glass rr:albedo -D res=96
study living-room "$(prep bitterli-living-room/scene.xml 128)" 'rr:throughput;rr:albedo' -D method=path
study staircase "$(prep bitterli-staircase2/scene.xml 128)" rr:mitsuba -D integrator=volpath
