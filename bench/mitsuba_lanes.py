"""Where Mitsuba 3's llvm_ad_rgb gains: paths of one length against paths that end at random.

    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so python3 bench/mitsuba_lanes.py \
        [--roulette target/release/roulette] [--res 128] [--spp 16] [--reps 2]

The built-in rooms (scenes/room.xml) three ways, the same file for every renderer:
  fixed, white  rho 0.95, max_depth 6, rr_depth 100: every path makes exactly 5 bounces
  fixed, dark   rho 0.1, the same: the same work (albedo changes no cost)
  rr, white     rho 0.95, unbounded, rr_depth 5: paths end at random, ~17 bounces on average

llvm_ad_rgb runs 8 paths per vector (AVX2) in one loop that lasts as long as the longest of
them, so where lengths vary its lanes idle; the per-ray cost of a renderer that traces one
path at a time does not depend on that. Render only, best of --reps, the renderers taking
turns in each rep (Mitsuba after an untimed warm-up render with the same seed, so its JIT is excluded;
roulette's own `time` line), 2 threads.
"""
import argparse
import os
import re
import subprocess
import sys
import time

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
CASES = [
    ("fixed, white", {"rho": "0.95", "le": "1", "max_depth": "6", "rr_depth": "100"}),
    ("fixed, dark", {"rho": "0.1", "le": "300", "max_depth": "6", "rr_depth": "100"}),
    ("rr, white", {"rho": "0.95", "le": "1", "max_depth": "-1", "rr_depth": "5"}),
]


def mitsuba(variant, res, spp, reps):
    """Samples/s per case for one variant, in a subprocess (one variant per process)."""
    code = f"""
import time, json, mitsuba as mi, numpy as np
mi.set_variant({variant!r})
out = []
for name, p in {CASES!r}:
    s = mi.load_file({os.path.join(REPO, 'scenes', 'room.xml')!r}, res="{res}", spp="{spp}", **p)
    best = 1e9
    for r in range({reps}):
        # Warm-up with the seed of the timed render (a new seed can mean a new kernel).
        np.array(mi.render(s, spp={spp}, seed=r + 1))
        t = time.time(); np.array(mi.render(s, spp={spp}, seed=r + 1)); best = min(best, time.time() - t)
    out.append({res}*{res}*{spp} / best)
print("RESULT", json.dumps(out))
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    m = re.search(r"RESULT (.*)", p.stdout)
    if not m:
        sys.exit(f"{variant} failed:\n{p.stderr[-2000:]}")
    import json
    return json.loads(m.group(1))


def roulette(exe, res, spp, reps):
    out, rays = [], []
    for _, p in CASES:
        best, rps = 1e9, 0.0
        for r in range(reps):
            args = [exe, "render", os.path.join(REPO, "scenes", "room.xml"), "-D", f"res={res}", "-D", f"spp={spp}",
                    "--seed", str(r + 1), "--quiet", "-o", "/tmp/mitsuba_lanes.exr"]
            for k, v in p.items():
                args += ["-D", f"{k}={v}"]
            e = subprocess.run(args, capture_output=True, text=True)
            t = re.search(r"time ([0-9.]+) s, .*?([0-9.]+) rays/sample", e.stderr)
            if e.returncode != 0 or not t:
                sys.exit(f"roulette failed: {e.stderr[-2000:]}")
            best = min(best, float(t.group(1)))
            rps = float(t.group(2))
        out.append(res * res * spp / best)
        rays.append(rps)
    return out, rays


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--roulette", default=os.path.join(REPO, "target", "release", "roulette"))
    ap.add_argument("--res", type=int, default=128)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--reps", type=int, default=2)
    a = ap.parse_args()
    t0 = time.time()
    # Interleaved: every renderer once per rep (this machine drifts by 20–30% over minutes),
    # best of the reps per renderer and case.
    llvm, scalar, ours = [0.0] * len(CASES), [0.0] * len(CASES), [0.0] * len(CASES)
    for _ in range(a.reps):
        llvm = [max(x, y) for x, y in zip(llvm, mitsuba("llvm_ad_rgb", a.res, a.spp, 1))]
        scalar = [max(x, y) for x, y in zip(scalar, mitsuba("scalar_rgb", a.res, a.spp, 1))]
        o, rays = roulette(a.roulette, a.res, a.spp, 1)
        ours = [max(x, y) for x, y in zip(ours, o)]
    print(f"{a.res}², {a.spp} spp, best of {a.reps}, {time.time() - t0:.0f} s in all")
    print("| case | rays/sample (roulette) | roulette | scalar_rgb | llvm_ad_rgb | roulette/llvm | "
          "llvm M rays/s | roulette M rays/s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for (name, _), o, s, l, r in zip(CASES, ours, scalar, llvm, rays):
        print(f"| {name} | {r:.2f} | {o / 1e6:.3f} M | {s / 1e6:.3f} M | {l / 1e6:.3f} M | {o / l:.2f}× | "
              f"{l * r / 1e6:.2f} | {o * r / 1e6:.2f} |")


if __name__ == "__main__":
    main()
