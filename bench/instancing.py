"""Instancing: load + build time, acceleration-structure memory, peak RSS and render time of
a scene with N instances of one shape group (a UV sphere of ~2·R² triangles, read from a
PLY file), per backend, for one or more roulette binaries (e.g. one that copied instances
into the scene, before instancing moved into the accelerators, against the current one).

    python3 bench/instancing.py [--n 64] [--rings 224] [--reps 2] [BINARY ...]

Default binary: target/release/roulette. Each run is a fresh process; "load + build" and
"time" are roulette's own summary lines, peak RSS from /usr/bin/time, accel memory from the
summary's build line (the structure's own bytes; a binary that does not print it shows
nan). Best of --reps.
"""
import argparse
import os
import re
import subprocess
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def write_sphere_ply(path, rings):
    """A UV sphere of radius 1 with `rings` latitude bands and 2·rings longitude segments."""
    th = np.linspace(0, np.pi, rings + 1)
    ph = np.linspace(0, 2 * np.pi, 2 * rings, endpoint=False)
    t, p = np.meshgrid(th, ph, indexing="ij")
    v = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    faces = []
    seg = 2 * rings
    for i in range(rings):
        for j in range(seg):
            a, b = i * seg + j, i * seg + (j + 1) % seg
            c, d = a + seg, b + seg
            if i > 0:
                faces.append((a, b, d))
            if i < rings - 1:
                faces.append((a, d, c))
    f = np.array(faces, dtype="<i4")
    with open(path, "wb") as out:
        out.write(
            (
                "ply\nformat binary_little_endian 1.0\n"
                f"element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
                f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
            ).encode()
        )
        out.write(v.astype("<f4").tobytes())
        rec = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", 3)])
        rec["n"], rec["i"] = 3, f
        out.write(rec.tobytes())
    return len(f)


def scene_text(n):
    k = int(round(n**0.5))
    inst = []
    for i in range(n):
        x, z = (i % k - (k - 1) / 2) * 2.5, (i // k - (k - 1) / 2) * 2.5
        inst.append(
            f'<shape type="instance"><ref id="g"/><transform name="to_world">'
            f'<rotate y="1" angle="{17 * i % 360}"/><translate x="{x}" y="1" z="{z}"/></transform></shape>'
        )
    return f"""<scene version="3.0.0">
  <integrator type="path"><integer name="max_depth" value="6"/></integrator>
  <sensor type="perspective"><float name="fov" value="50"/>
    <transform name="to_world"><lookat origin="0, {k * 1.6}, {k * 2.2}" target="0, 0, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sample_count" value="16"/></sampler>
    <film type="hdrfilm"><integer name="width" value="128"/><integer name="height" value="128"/></film></sensor>
  <emitter type="constant"><rgb name="radiance" value="0.8"/></emitter>
  <shape type="rectangle"><transform name="to_world"><scale value="{k * 3}"/><rotate x="1" angle="-90"/></transform>
    <bsdf type="diffuse"/></shape>
  <shape type="shapegroup" id="g">
    <shape type="ply"><string name="filename" value="sphere.ply"/><bsdf type="roughconductor"/></shape>
  </shape>
  {chr(10).join(inst)}
</scene>"""


def run(binary, scene, accel, tmp):
    cmd = ["/usr/bin/time", "-v", binary, "render", scene, "--accel", accel, "-o", os.path.join(tmp, "o.exr")]
    r = subprocess.run(cmd, capture_output=True, text=True, check=True)
    load = float(re.search(r"load \+ build ([\d.]+) s", r.stderr).group(1))
    build = float(re.search(r"build ([\d.]+) s[,)]", r.stderr).group(1))
    mb = re.search(r"build [\d.]+ s, ([\d.]+) MB\)", r.stderr)
    render = float(re.search(r"time ([\d.]+) s", r.stderr).group(1))
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", r.stderr).group(1)) / 1024
    tris = int(re.search(r"(\d+) triangles", r.stderr).group(1))
    mean = re.search(r"image mean \(linear RGB\): ([\d.]+ [\d.]+ [\d.]+)", r.stderr).group(1)
    accel_mb = float(mb.group(1)) if mb else float("nan")
    return dict(load=load, build=build, render=render, rss=rss, tris=tris, mean=mean, accel_mb=accel_mb)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("binaries", nargs="*")
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--rings", type=int, default=224)
    ap.add_argument("--reps", type=int, default=2)
    a = ap.parse_args()
    bins = a.binaries or [os.path.join(HERE, "..", "target", "release", "roulette")]
    with tempfile.TemporaryDirectory() as tmp:
        nt = write_sphere_ply(os.path.join(tmp, "sphere.ply"), a.rings)
        scene = os.path.join(tmp, "scene.xml")
        open(scene, "w").write(scene_text(a.n))
        print(f"{a.n} instances of a {nt}-triangle sphere ({a.n * nt} triangles instanced), 128², 16 spp\n")
        print("| binary | backend | triangles | load + build s | build s | accel MB | peak RSS MB | render s | image mean |")
        print("|---|---|---:|---:|---:|---:|---:|---:|---|")
        for b in bins:
            for accel in ["bvh", "embree"]:
                rs = [run(b, scene, accel, tmp) for _ in range(a.reps)]
                best = lambda k: min(r[k] for r in rs)
                r = rs[0]
                print(
                    f"| {os.path.relpath(b)} | {accel} | {r['tris']} | {best('load'):.3f} | {best('build'):.3f} | "
                    f"{r['accel_mb']:.1f} | {best('rss'):.0f} | {best('render'):.3f} | {r['mean']} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
