"""The gallery in docs/gallery: the real scenes of ../shared/scenes/real as roulette renders
them, beside Mitsuba 3's (scalar_rgb) rendering of the same file, as small sRGB PNGs.
A development tool (pip install mitsuba numpy; a release build):

    python3 reference/make_gallery.py [--res 320] [--spp 256]

Each scene is prepared as reference/compare_real_scenes.py prepares it (film --res wide,
integrator=path, the same EDITS for both renderers) and rendered once by each with --spp
samples per pixel. docs/gallery/README.md lists the images, image means and commands.
"""
import argparse
import importlib.util
import os
import re
import subprocess
import tempfile
import time

import mitsuba as mi
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("compare", os.path.join(HERE, "compare_real_scenes.py"))
compare = importlib.util.module_from_spec(spec)
spec.loader.exec_module(compare)
OUT = os.path.join(HERE, "..", "docs", "gallery")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*")
    ap.add_argument("--res", type=int, default=320)
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--roulette", default=os.path.join(HERE, "..", "target", "release", "roulette"))
    a = ap.parse_args()
    mi.set_variant("scalar_rgb")
    mi.set_log_level(mi.LogLevel.Error)
    os.makedirs(OUT, exist_ok=True)
    rows = []
    for rel in a.scenes or compare.DEFAULT:
        path, defs = compare.prepare(rel, a.res, always_copy=True)
        tmp = tempfile.mkdtemp()
        name = rel.replace("/", "-").replace(".xml", "")
        t0 = time.time()
        scene = mi.load_file(path, **defs)
        theirs = np.array(mi.render(scene, spp=a.spp, seed=1), dtype=np.float32)[..., :3]
        t_m = time.time() - t0
        out = os.path.join(tmp, "r.exr")
        cmd = [a.roulette, "render", path, "--spp", str(a.spp), "--quiet", "-o", out]
        for k, v in defs.items():
            cmd += ["-D", f"{k}={v}"]
        t0 = time.time()
        subprocess.run(cmd, check=True, capture_output=True)
        t_r = time.time() - t0
        ours = np.array(mi.Bitmap(out), dtype=np.float32)[..., :3]
        gap = np.ones((ours.shape[0], 4, 3), dtype=np.float32)
        side = np.concatenate([ours, gap, theirs], axis=1)
        mi.util.write_bitmap(os.path.join(OUT, f"{name}.png"), np.clip(side, 0, None))
        rows.append((rel, name, ours.shape[1], ours.shape[0], ours.mean((0, 1)), theirs.mean((0, 1)), t_r, t_m, defs))
        print(rel, "done", flush=True)
    readme = os.path.join(OUT, "README.md")
    if a.scenes and os.path.exists(readme):
        # Some scenes only: their sections are replaced (or added), the others kept.
        text = open(readme).read()
        for rel, name, w, h, mo, mm, tr, tm, defs in rows:
            section = _section(rel, name, w, h, mo, mm, defs, a.spp)
            pat = re.compile(r"## " + re.escape(rel) + r"\n.*?(?=\n## |\Z)", re.S)
            text = pat.sub(lambda _: section.rstrip("\n"), text) if pat.search(text) else text.rstrip("\n") + "\n\n" + section
        with open(readme, "w") as f:
            f.write(text.rstrip("\n") + "\n")
        return
    with open(readme, "w") as f:
        f.write("# Gallery: real scenes, roulette (left) and Mitsuba 3.9.1 scalar_rgb (right)\n\n")
        f.write(f"Made by `python3 reference/make_gallery.py --res {a.res} --spp {a.spp}`: each scene of\n")
        f.write("`../shared/scenes/real` prepared as `reference/compare_real_scenes.py` prepares it (film\n")
        f.write(f"{a.res} pixels wide, `integrator=path` (`volpath` where media matter), its EDITS for missing files and what Mitsuba 3 cannot\n")
        f.write(f"load), {a.spp} spp in each renderer, linear RGB to 8-bit sRGB without tone mapping. One\n")
        f.write("render each: the means differ by noise (`compare_real_scenes.py` measures the agreement).\n")
        f.write("No timings here: speed is measured by the benchmarks (BENCHMARKS.md).\n\n")
        for rel, name, w, h, mo, mm, tr, tm, defs in rows:
            f.write(_section(rel, name, w, h, mo, mm, defs, a.spp))


def _section(rel, name, w, h, mo, mm, defs, spp):
    d = " ".join(f"-D {k}={v}" for k, v in defs.items())
    fmt = lambda v: "(" + ", ".join(f"{x:.4f}" for x in v) + ")"
    return (f"## {rel}\n\n![{name}]({name}.png)\n\n"
            f"{w}×{h}; image mean roulette {fmt(mo)}, Mitsuba {fmt(mm)}. "
            "Roulette's command on the prepared copy: "
            f"`roulette render scene.xml --spp {spp} {d}`\n\n")


if __name__ == "__main__":
    main()
