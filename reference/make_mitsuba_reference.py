"""Mitsuba 3 reference of a test scene for roulette's block z-test (tests/mitsuba_plugins.rs).

    pip install mitsuba numpy
    python3 reference/make_mitsuba_reference.py --scene reference/scenes/roughconductor.xml \
        --name roughconductor [--res 128] [--runs 16] [--spp 256] [--block 4] [--variant scalar_rgb]

Loads the scene with res=, renders K independent runs (`mi.render(scene, seed=k, spp=)`,
k = 0..K-1) and writes, next to this script:

  NAME-mitsuba-mean.exr   (res/block)² RGB float32: the mean over runs of each run's
                          block×block-pixel block means.
  NAME-mitsuba-var.exr    the variance of those means, from the spread over runs:
                          var_k(block mean of run k, ddof=1) / K (K − 1 degrees of freedom).
  NAME-mitsuba.json       versions, settings, time, image mean and its standard error.

Row 0 is the top of the image, as Mitsuba writes it (and roulette).
"""
import argparse
import json
import os
import time

import mitsuba as mi
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", required=True)
    ap.add_argument("--name", required=True)
    ap.add_argument("--variant", default="scalar_rgb")
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--res", type=int, default=128)
    ap.add_argument("--block", type=int, default=4)
    args = ap.parse_args()
    mi.set_variant(args.variant)
    import drjit as dr

    K, b, r = args.runs, args.block, args.res
    assert r % b == 0
    scene = mi.load_file(args.scene, res=r, spp=args.spp)
    blocks, means, times = [], [], []
    for k in range(K):
        t0 = time.perf_counter()
        img = np.array(mi.render(scene, seed=k, spp=args.spp), dtype=np.float64)
        times.append(time.perf_counter() - t0)
        assert img.shape == (r, r, 3) and np.all(np.isfinite(img))
        blocks.append(img.reshape(r // b, b, r // b, b, 3).mean(axis=(1, 3)))
        means.append(img.reshape(-1, 3).mean(axis=0))
        print(f"run {k + 1}/{K}: {times[-1]:.1f} s, mean {means[-1]}", flush=True)
    blocks, means = np.stack(blocks), np.stack(means)
    mean, var = blocks.mean(axis=0), blocks.var(axis=0, ddof=1) / K
    out = lambda s: os.path.join(HERE, f"{args.name}-mitsuba-{s}")
    mi.Bitmap(np.ascontiguousarray(mean, dtype=np.float32)).write(out("mean.exr"))
    mi.Bitmap(np.ascontiguousarray(var, dtype=np.float32)).write(out("var.exr"))
    info = {
        "scene": os.path.relpath(args.scene, os.path.join(HERE, "..")),
        "mitsuba_version": mi.__version__,
        "drjit_version": dr.__version__,
        "variant": args.variant,
        "res": r,
        "block": b,
        "spp_per_run": args.spp,
        "runs": K,
        "seeds": list(range(K)),
        "time_s_per_run": [round(t, 2) for t in times],
        "image_mean_rgb": means.mean(axis=0).tolist(),
        "image_mean_stderr_rgb": (means.std(axis=0, ddof=1) / np.sqrt(K)).tolist(),
    }
    with open(out("info.json"), "w") as f:
        json.dump(info, f, indent=2)
        f.write("\n")
    print(json.dumps(info["image_mean_rgb"]), json.dumps(info["image_mean_stderr_rgb"]))


if __name__ == "__main__":
    main()
