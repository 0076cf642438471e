# Shared by bench/learned_study.sh, learned_oracle.sh and learned_why.sh (sourced, not run).
# prep SCENE WIDTH: a shrunk copy of ../shared/scenes/real/SCENE (reference/compare_real_scenes.py).
prep() {
    python3 -c "import sys; sys.path.insert(0, 'reference'); import compare_real_scenes as c; print(c.prepare('$1', $2, always_copy=True)[0])"
}
# summary DIR: a study's strategies against the best classic rule, by relMSE and by own error.
summary() {
    python3 - "$1" <<'PY'
import json, sys
d = json.load(open(sys.argv[1] + "/metrics.json"))
classic = [s for s in d["strategies"] if not s.get("learned")] or d["strategies"]
best = max(classic, key=lambda s: s["efficiency"])
best_own = max(classic, key=lambda s: s["own_efficiency"])
print(f"{d['scene']} ({d['width']}×{d['height']}, {d['mode']}, {d['runs']} runs); best classic rule: {best['name']}")
for s in d["strategies"]:
    m = s["metrics"]
    print(f"  {s['name'][:40]:40s} spp {s['spp']:8.1f} rays/sample {s['rays_per_sample']:6.2f} relMSE {m['rel_mse']:.3e} "
          f"(variance {m['rel_variance']:.3e}) efficiency {s['efficiency']:.4g} ± {s['efficiency_se']:.2g} "
          f"vs best classic {s['efficiency'] / best['efficiency']:.2f}× (own error "
          f"{s['own_efficiency'] / best_own['own_efficiency']:.2f}×)")
PY
}
