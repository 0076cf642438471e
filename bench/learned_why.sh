#!/usr/bin/env bash
# Why EARS gains less than the paper on the interiors (BENCHMARKS.md, "Learned termination:
# a perfect pixel estimate, the driver's share, longer budgets"), after learned_oracle.sh:
# 1. the learned driver's share of the time on each interior: rr:mitsuba plainly and through
#    the driver with every iteration a pretraining one (`ears,pretrain=1000000`: the same
#    paths, plus the records, their reduction, the cache builds and image statistics), at
#    equal spp, alternating, median of REPS;
# 2. Veach's door at a longer budget (SECONDS per run, 2 runs): does training amortise?
# Usage: bench/learned_why.sh [REPS] [SECONDS]   (~12 min at 3, 60)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=bench/learned_lib.sh
. bench/learned_lib.sh
reps=${1:-3}; t=${2:-60}
cargo build --release --quiet
r=target/release/roulette
out=target/learned-oracle
mkdir -p "$out"
ajar=$(prep bitterli-veach-ajar/scene.xml 160)
living=$(prep bitterli-living-room/scene.xml 128)
stairs=$(prep bitterli-staircase2/scene.xml 128)
for sc in "$ajar -D integrator=path --spp 128" "$living -D method=path --spp 128" "$stairs -D integrator=volpath --spp 64"; do
    a=(); b=()
    for ((i = 0; i < reps; i++)); do
        # shellcheck disable=SC2086
        a+=("$($r render $sc --quiet -o /tmp/lw-$$.exr 2>&1 | awk '/^  time/ {print $2}')")
        # shellcheck disable=SC2086
        b+=("$($r render $sc --termination ears,pretrain=1000000 --quiet -o /tmp/lw-$$.exr 2>&1 | awk '/^  time/ {print $2}')")
    done
    python3 - "$sc" "${a[*]}" "${b[*]}" <<'PY'
import statistics, sys
sc, a, b = sys.argv[1], [float(x) for x in sys.argv[2].split()], [float(x) for x in sys.argv[3].split()]
print(f"{sc.split()[0][-40:]:40s} {' '.join(sc.split()[1:]):28s} plain {statistics.median(a):.3f} s  "
      f"learned driver {statistics.median(b):.3f} s  ratio {statistics.median(b) / statistics.median(a):.3f}")
PY
done
rm -f /tmp/lw-$$.exr
oracle="$out/veach-ajar-oracle.exr"
[ -e "$oracle" ] || "$r" render "$ajar" -D integrator=path --spp 1024 --seed 1000 -o "$oracle" --quiet
"$r" study "$ajar" -D integrator=path --strategies "rr:albedo;ears;ears,estimate=$oracle" --time "$t" --runs 2 \
    --reference-spp 4096 --out "$out/veach-ajar-$t" --quiet
python3 - "$out/veach-ajar-$t" <<'PY'
import json, sys
d = json.load(open(sys.argv[1] + "/metrics.json"))
best = d["strategies"][0]
for s in d["strategies"]:
    print(f"  {s['name'][:40]:40s} spp {s['spp']:8.1f} relMSE {s['metrics']['rel_mse']:.3e} "
          f"efficiency {s['efficiency']:.4g} ± {s['efficiency_se']:.2g} vs rr:albedo {s['efficiency'] / best['efficiency']:.2f}×")
PY
