"""Make the Mitsuba 3 reference of the output variables (`--aov`) on the Cornell box.

Run (from the repo root, after `pip install mitsuba numpy`):

    python3 reference/make_aov_reference.py          # scalar_rgb, ~1 min on 2 cores

It loads scenes/cornell-box.xml at res=64 with Mitsuba's `aov` integrator in place of `path`
(aovs "albedo:albedo,N:sh_normal,depth:depth,P:position"), renders K=8 independent runs of
64 spp (seeds 0..7) and writes:

  cornell-box-mitsuba-aov.exr   64x64 float32, channels albedo.R/G/B, N.X/Y/Z, depth.T,
                                P.X/Y/Z: the mean over the runs (512 spp).
  cornell-box-mitsuba-aov.json  mitsuba version, variant, spp, runs, and per channel the
                                image mean and its standard error over runs (ddof=1, /sqrt K)
                                of a single 64-spp run's image mean.

Every surface of the box is diffuse, where Mitsuba's albedo (the diffuse reflectance) and
roulette's (the directional albedo) are the same quantity.
"""
import json
import os
import re
import time

import mitsuba as mi
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SCENE = os.path.join(HERE, "..", "scenes", "cornell-box.xml")
AOVS = "albedo:albedo,N:sh_normal,depth:depth,P:position"
K, SPP, RES = 8, 64, 64


def main():
    mi.set_variant("scalar_rgb")
    text = open(SCENE).read()
    text = re.sub(r'<integrator type="path">.*?</integrator>',
                  f'<integrator type="aov"><string name="aovs" value="{AOVS}"/></integrator>', text, flags=re.S)
    scene = mi.load_string(text, res=RES)
    names = scene.integrator().aov_names()
    t0 = time.time()
    runs = [np.array(mi.render(scene, seed=k, spp=SPP)) for k in range(K)]
    secs = time.time() - t0
    stack = np.stack(runs)  # K, H, W, C: R, G, B, (A), then the AOVs
    aov = stack[..., -len(names):]
    mean = aov.mean(axis=0)
    bmp = mi.Bitmap(mean.astype(np.float32), channel_names=list(names))
    bmp.write(os.path.join(HERE, "cornell-box-mitsuba-aov.exr"))
    img_means = aov.mean(axis=(1, 2))  # K, C
    info = {
        "mitsuba": mi.__version__, "variant": mi.variant(), "spp_per_run": SPP, "runs": K, "res": RES,
        "aovs": AOVS, "seconds": secs,
        "channels": {n: {"mean": float(img_means[:, i].mean()),
                         "run_mean_se": float(img_means[:, i].std(ddof=1))}
                     for i, n in enumerate(names)},
    }
    json.dump(info, open(os.path.join(HERE, "cornell-box-mitsuba-aov.json"), "w"), indent=2)
    print(json.dumps(info, indent=2))


if __name__ == "__main__":
    main()
