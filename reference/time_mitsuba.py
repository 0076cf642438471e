"""Time Mitsuba 3 on the Cornell box scene (benchmark numbers for mitsuba-timings.md).

Run:  python3 reference/time_mitsuba.py [--variants scalar_rgb llvm_ad_rgb]
                                         [--spp 64] [--res 256] [--reps 3]
                                         [--max-depths -1 65]

For each variant and max_depth it loads /work/shared/scenes/cornell-box.xml
(or --scene), does one warm-up render (not timed; for llvm_ad_rgb this
includes JIT compilation), then times --reps renders with distinct seeds.
Scene loading is excluded. Each timed render is forced to completion by
converting the result to numpy. Prints seconds, samples/s = res*res*spp/s,
and process CPU time / wall time per render (about the thread count when the
machine is otherwise idle; lower means other load stole cores).
"""
import argparse
import os
import time

import mitsuba as mi
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_SCENE = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "scenes", "cornell-box.xml"))
if not os.path.exists(DEFAULT_SCENE):
    DEFAULT_SCENE = "/work/shared/scenes/cornell-box.xml"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default=DEFAULT_SCENE)
    ap.add_argument("--variants", nargs="+", default=["scalar_rgb", "llvm_ad_rgb"])
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--max-depths", nargs="+", type=int, default=[-1, 65])
    args = ap.parse_args()

    print(f"mitsuba {mi.__version__}, os.cpu_count()={os.cpu_count()}")
    for variant in args.variants:
        mi.set_variant(variant)
        import drjit as dr
        threads = dr.thread_count()
        for md in args.max_depths:
            scene = mi.load_file(args.scene, res=args.res, spp=args.spp,
                                 max_depth=md, rr_depth=5)
            np.array(mi.render(scene, seed=1000, spp=args.spp))  # warm-up
            times, cpu_ratio = [], []
            for r in range(args.reps):
                t0, c0 = time.perf_counter(), time.process_time()
                img = np.array(mi.render(scene, seed=r, spp=args.spp))
                times.append(time.perf_counter() - t0)
                cpu_ratio.append((time.process_time() - c0) / times[-1])
            n = args.res * args.res * args.spp
            rates = [n / t for t in times]
            print(f"{variant:12s} max_depth={md:3d} threads={threads} "
                  f"times_s={[round(t, 3) for t in times]} "
                  f"samples_per_s={[round(r / 1e6, 3) for r in rates]}M "
                  f"median={np.median(rates) / 1e6:.3f}M "
                  f"cpu/wall={[round(c, 2) for c in cpu_ratio]} mean_rgb={img.reshape(-1, 3).mean(0)}",
                  flush=True)


if __name__ == "__main__":
    main()
