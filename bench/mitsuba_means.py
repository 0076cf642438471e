"""Image means of one scene file by roulette and by Mitsuba 3 (scalar_rgb), with a z-score.

    python3 bench/mitsuba_means.py SCENE.xml [--res 32] [--spp 256] [--seeds 8]
        [--roulette target/release/roulette]

Each renderer renders the file `--seeds` times (seeds 0..N-1 for Mitsuba, 1..N for
roulette: independent images) at the same res and spp; the image mean per channel is
averaged over the seeds, its standard error is the spread between seeds / sqrt(N), and z is
the difference over the root of the two squared errors. A development check (Mitsuba is
not needed by the tests): |z| < 4 per channel is agreement.
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile

import numpy as np

ap = argparse.ArgumentParser()
ap.add_argument("scene")
ap.add_argument("--res", type=int, default=32)
ap.add_argument("--spp", type=int, default=256)
ap.add_argument("--seeds", type=int, default=8)
ap.add_argument("--roulette", default="target/release/roulette")
a = ap.parse_args()

import mitsuba as mi  # noqa: E402

mi.set_variant("scalar_rgb")
scene = mi.load_file(a.scene, res=a.res, spp=a.spp)
m = np.array([np.array(mi.render(scene, seed=s, spp=a.spp))[:, :, :3].reshape(-1, 3).mean(0) for s in range(a.seeds)])

r = []
with tempfile.TemporaryDirectory() as d:
    for s in range(1, a.seeds + 1):
        cmd = [a.roulette, "render", a.scene, "-D", f"res={a.res}", "-D", f"spp={a.spp}", "--seed", str(s),
               "-o", os.path.join(d, "out.exr")]
        err = subprocess.run(cmd, capture_output=True, text=True, check=True).stderr
        line = re.search(r"image mean \(linear RGB\): ([^(]+)", err).group(1)
        r.append([float(x) for x in line.split()])
r = np.array(r)


def mean_se(v):
    return v.mean(0), v.std(0, ddof=1) / np.sqrt(len(v))


(mm, ms), (rm, rs) = mean_se(m), mean_se(r)
z = (rm - mm) / np.sqrt(ms**2 + rs**2)
print(f"{a.scene} at {a.res}² and {a.spp} spp, {a.seeds} seeds each")
print("  mitsuba scalar_rgb", " ".join(f"{x:.6f} ± {e:.6f}" for x, e in zip(mm, ms)))
print("  roulette          ", " ".join(f"{x:.6f} ± {e:.6f}" for x, e in zip(rm, rs)))
print("  z", " ".join(f"{x:+.2f}" for x in z))
sys.exit(0 if np.all(np.abs(z) < 4) else 1)
