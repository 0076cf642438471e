# Shared by bench/learned_study.sh, learned_oracle.sh and learned_why.sh (sourced, not run).
# prep SCENE WIDTH: a shrunk copy of ../shared/scenes/real/SCENE (reference/compare_real_scenes.py).
prep() {
    python3 -c "import sys; sys.path.insert(0, 'reference'); import compare_real_scenes as c; print(c.prepare('$1', $2, always_copy=True)[0])"
}
# interiors: builds the release binary and sets r (its path), refs (the 60 s × 4 studies'
# references, or REFS) and aj, lv, st (shrunk copies of Veach's door at 160 wide, the living
# room and the staircase at 128), as the interior scripts use them.
interiors() {
    cargo build --release --quiet
    r=target/release/roulette
    refs=${REFS:-target/learned-studies-60x4}
    aj=$(prep bitterli-veach-ajar/scene.xml 160)
    lv=$(prep bitterli-living-room/scene.xml 128)
    st=$(prep bitterli-staircase2/scene.xml 128)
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
