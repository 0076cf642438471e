"""Make the Mitsuba 3 reference of the Cornell box for roulette's block z-test.

Run (from the repo root, after `pip install mitsuba numpy`):

    python3 reference/make_cornell_reference.py            # scalar_rgb, ~5-6 min on 2 cores
    python3 reference/make_cornell_reference.py --variant llvm_ad_rgb   # needs libLLVM >= 16

Options: --scene PATH (default ../shared/scenes/cornell-box.xml next to the repo,
else /work/shared/scenes/cornell-box.xml), --runs K (16), --spp (256),
--res (256), --block (4), --out-dir (this script's folder).

It loads the scene with res=256, max_depth=-1 (unbounded), rr_depth=5, renders
K=16 independent runs of 256 spp each (`mi.render(scene, seed=k, spp=256)`,
k = 0..K-1), and writes into --out-dir:

  cornell-box-mitsuba-mean64.exr  64x64 RGB float32: mean over runs of the
                                  per-run 4x4-pixel block means (= block mean
                                  of the K-run mean image, 4096 spp total).
  cornell-box-mitsuba-var64.exr   64x64 RGB float32: variance of those block
                                  means, estimated from the spread over runs:
                                  var_k(block mean of run k, ddof=1) / K.
  cornell-box-mitsuba.json        mitsuba version, variant, spp, runs, seeds,
                                  time taken, per-channel image mean and its
                                  standard error (std over runs, ddof=1, /sqrt K).

Pixel (row 0) is the top of the image, as Mitsuba writes it. The variance map
has K-1 = 15 degrees of freedom, so it is itself noisy (~±35% relative).

llvm_ad_rgb: drjit finds /usr/lib/x86_64-linux-gnu/libLLVM*.so.* or uses
DRJIT_LIBLLVM_PATH. LLVM 15 (Debian bookworm's default) aborts with
"Cannot select ... fminimum"; Debian's libllvm19 works. Both variants give
the same image in expectation (not bit-identical: different RNG streams).
"""
import argparse
import json
import os
import time

_LLVM19 = "/usr/lib/x86_64-linux-gnu/libLLVM-19.so"
if "DRJIT_LIBLLVM_PATH" not in os.environ and os.path.exists(_LLVM19):
    os.environ["DRJIT_LIBLLVM_PATH"] = _LLVM19  # must be set before drjit loads

import mitsuba as mi  # noqa: E402
import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_SCENE = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "scenes", "cornell-box.xml"))
if not os.path.exists(DEFAULT_SCENE):
    DEFAULT_SCENE = "/work/shared/scenes/cornell-box.xml"


def block_mean(img, b):
    h, w, c = img.shape
    return img.reshape(h // b, b, w // b, b, c).mean(axis=(1, 3))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=DEFAULT_SCENE)
    ap.add_argument("--variant", default="scalar_rgb")
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--block", type=int, default=4)
    ap.add_argument("--out-dir", default=HERE)
    args = ap.parse_args()

    mi.set_variant(args.variant)
    import drjit as dr

    K, b = args.runs, args.block
    assert args.res % b == 0
    scene = mi.load_file(args.scene, res=args.res, spp=args.spp, max_depth=-1, rr_depth=5)

    seeds = list(range(K))
    blocks, run_means, run_times = [], [], []
    t_all = time.perf_counter()
    for k in seeds:
        t0 = time.perf_counter()
        img = np.array(mi.render(scene, seed=k, spp=args.spp), dtype=np.float64)
        run_times.append(time.perf_counter() - t0)
        assert img.shape == (args.res, args.res, 3), img.shape
        assert np.all(np.isfinite(img))
        blocks.append(block_mean(img, b))
        run_means.append(img.reshape(-1, 3).mean(axis=0))
        print(f"run {k:2d}/{K}: {run_times[-1]:.1f} s, mean rgb {run_means[-1]}", flush=True)
    total = time.perf_counter() - t_all

    blocks = np.stack(blocks)                      # K x 64 x 64 x 3
    mean64 = blocks.mean(axis=0)                   # = block mean of per-pixel mean
    var64 = blocks.var(axis=0, ddof=1) / K         # variance of mean64
    run_means = np.stack(run_means)                # K x 3
    img_mean = run_means.mean(axis=0)
    img_se = run_means.std(axis=0, ddof=1) / np.sqrt(K)

    os.makedirs(args.out_dir, exist_ok=True)
    p_mean = os.path.join(args.out_dir, "cornell-box-mitsuba-mean64.exr")
    p_var = os.path.join(args.out_dir, "cornell-box-mitsuba-var64.exr")
    mi.Bitmap(np.ascontiguousarray(mean64, dtype=np.float32)).write(p_mean)
    mi.Bitmap(np.ascontiguousarray(var64, dtype=np.float32)).write(p_var)

    info = {
        "scene": os.path.basename(args.scene),
        "mitsuba_version": mi.__version__,
        "drjit_version": dr.__version__,
        "variant": args.variant,
        "threads": dr.thread_count(),
        "res": args.res,
        "max_depth": -1,
        "rr_depth": 5,
        "spp_per_run": args.spp,
        "runs": K,
        "total_spp": K * args.spp,
        "seeds": seeds,
        "block": b,
        "time_s_total": round(total, 2),
        "time_s_per_run": [round(t, 2) for t in run_times],
        "image_mean_rgb": img_mean.tolist(),
        "image_mean_stderr_rgb": img_se.tolist(),
        "run_means_rgb": run_means.tolist(),
        "files": [os.path.basename(p_mean), os.path.basename(p_var)],
    }
    with open(os.path.join(args.out_dir, "cornell-box-mitsuba.json"), "w") as f:
        json.dump(info, f, indent=2)
        f.write("\n")

    print(f"variant {args.variant}, {K} runs x {args.spp} spp, {total:.1f} s")
    for name, m, s in zip("RGB", img_mean, img_se):
        print(f"  image mean {name}: {m:.6f} +- {s:.6f}")
    print(f"  relative block std (median over blocks): "
          f"{np.median(np.sqrt(var64) / np.maximum(mean64, 1e-12)):.4f}")
    print(f"wrote {p_mean}, {p_var}")


if __name__ == "__main__":
    main()
