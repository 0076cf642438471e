"""Load time and peak memory of a textured interior (Bitterli's living room, 65 OBJ meshes,
143k triangles, five JPEG/PNG textures and an EXR environment) in roulette and in
Mitsuba 3.9.1 (scalar_rgb), each in a fresh process, REPS times interleaved.

    python3 bench/load_time.py [--reps 3] [SCENE.xml]

roulette: `roulette render` of a 1×1-pixel, 1-spp copy of the scene (its "load + build" line
is the time to parse, read meshes and images and build the BVH; peak RSS from
/usr/bin/time). Mitsuba: `mi.load_file` in Python, timed around the call; its peak RSS
includes the Python interpreter and the mitsuba module, so the RSS of a process that only
imports mitsuba is printed too. Both get the same prepared copy (reference/compare_real_scenes.py's
edits, so that Mitsuba 3 loads it).
"""
import argparse
import importlib.util
import os
import re
import statistics
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("compare", os.path.join(HERE, "..", "reference", "compare_real_scenes.py"))


def peak_rss_mb(cmd):
    r = subprocess.run(["/usr/bin/time", "-v"] + cmd, capture_output=True, text=True, check=True)
    kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", r.stderr).group(1))
    return kb / 1024, r


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default="bitterli-living-room/scene.xml")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--roulette", default=os.path.join(HERE, "..", "target", "release", "roulette"))
    a = ap.parse_args()
    import mitsuba  # noqa: F401  (fails early if missing)

    compare = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(compare)
    path, defs = compare.prepare(a.scene, 1, always_copy=True)
    mit_code = (
        "import time, mitsuba as mi; mi.set_variant('scalar_rgb'); mi.set_log_level(mi.LogLevel.Error); "
        f"t = time.time(); s = mi.load_file({path!r}, **{defs!r}); print('LOAD', time.time() - t)"
    )
    base_mb, _ = peak_rss_mb([sys.executable, "-c", "import mitsuba as mi; mi.set_variant('scalar_rgb')"])
    rt, rm, mt, mm = [], [], [], []
    for _ in range(a.reps):
        cmd = [a.roulette, "render", path, "--spp", "1", "-o", os.path.join(tempfile.mkdtemp(), "x.exr")]
        for k, v in defs.items():
            cmd += ["-D", f"{k}={v}"]
        mb, r = peak_rss_mb(cmd)
        rt.append(float(re.search(r"load \+ build ([\d.]+) s", r.stderr).group(1)))
        rm.append(mb)
        mb, r = peak_rss_mb([sys.executable, "-c", mit_code])
        mt.append(float(re.search(r"LOAD ([\d.]+)", r.stdout).group(1)))
        mm.append(mb)
    med = statistics.median
    print(f"{a.scene}: load roulette {med(rt):.2f} s, Mitsuba {med(mt):.2f} s (ratio {med(mt) / med(rt):.2f}); "
          f"peak RSS roulette {med(rm):.0f} MB, Mitsuba {med(mm):.0f} MB (of which {base_mb:.0f} MB is Python + "
          f"the mitsuba module alone)")


if __name__ == "__main__":
    main()
