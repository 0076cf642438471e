"""Renders real scenes with roulette and Mitsuba 3 at low resolution and compares them:
image means (with standard errors from independent runs) and a 4×4-block z-test.
A development tool (needs `pip install mitsuba numpy` and a release build):

    python3 reference/compare_real_scenes.py [--res 64] [--spp 64] [--runs 4] [SCENE.xml ...]

Default scenes: those of ../shared/scenes/real that both renderers load. Each is loaded by
Mitsuba with res=/resx=/resy= and integrator=path where the file has such parameters, and
rendered by roulette with the same -D values; both use the file's own camera, filter and
max_depth. Files without a resolution parameter are rendered from a copy (in a temporary
folder, with a <path> back to the scene's own) whose film is --res wide; the same copy
applies the edits of EDITS (shapes whose files are missing from our copies of the scenes,
and what Mitsuba 3 cannot load), the same for both renderers.
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
REAL = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "scenes", "real"))
if not os.path.isdir(REAL):
    REAL = "/work/shared/scenes/real"
DEFAULT = [
    "bitterli-cornell-box/scene.xml",
    "bitterli-veach-mis/scene.xml",
    "bitterli-veach-bidir/scene.xml",
    "mitsuba-data/scenes/cbox/cbox.xml",
    "mitsuba-data/scenes/cbox/cbox-rgb.xml",
    "bitterli-torus/scene.xml",
    "bitterli-veach-ajar/scene.xml",
    "bitterli-living-room/scene.xml",
    "mitsuba-data/scenes/matpreview/matpreview.xml",
    "mitsuba-data/tests/scenes/instancing/test_instancing_path.xml",
    "bitterli-staircase2/scene.xml",
    "mitsuba-data/tests/scenes/various_shapes/test_various_shapes_path.xml",
    "mitsuba-data/tests/scenes/bsdf_spheres/test_textured_diffuse_path.xml",
    "mitsuba-data/tests/scenes/bsdf_spheres/test_arealight_path.xml",
    "mitsuba-data/tests/scenes/infinite_mirrors/scene_path.xml",
    "mitsuba-data/tests/scenes/floating_sphere/test_directional_direct.xml",
    "mitsuba-data/scenes/hello.xml",
]

# Scenes whose media matter: rendered with Mitsuba's volpath (roulette renders absorbing
# media under it), not path.
VOLUMETRIC = {"bitterli-staircase2/scene.xml": "volpath"}

# Per scene: (regex, replacement) applied to the copy both renderers read.
EDITS = {
    # Mitsuba 3.9.1's `direct` integrator adds its emitter samples of a delta light without
    # dividing by emitter_samples (4 here): its image is 4× too bright. Both render `path`
    # with max_depth 2 (what roulette renders `direct` as) instead.
    "mitsuba-data/scenes/hello.xml": [
        (r"<integrator type='direct'>.*?</integrator>", '<integrator type="path"><integer name="max_depth" value="2"/></integrator>'),
    ],
    # The two teapot meshes are missing from our copy (SOURCES.md).
    "bitterli-veach-ajar/scene.xml": [
        (r'<shape type="obj"[^>]*>\s*<string name="filename" value="models/Mesh00[09].obj"\s*/>.*?</shape>', ""),
    ],
    # Mitsuba 3 has no roughdiffuse (a 0.6 plugin): diffuse in both; and it rejects the
    # photon-mapping properties of the file's $method integrator when it is path.
    "bitterli-living-room/scene.xml": [
        (r'<bsdf type="roughdiffuse"\s*>(.*?)<float name="alpha" value="[^"]*"\s*/>', r'<bsdf type="diffuse">\1'),
        (r'<(integer|boolean) name="(photonCount|maxPasses|stepSnapshot|kNN|dualBuffer)"[^>]*/>', ""),
        # 0.x no-ops that Mitsuba 3 rejects (roulette accepts them): extEta 1 on a conductor,
        # the film's gamma, and trilinear filtering (roulette renders it as bilinear).
        (r'<float name="extEta" value="1"\s*/>', ""),
        (r'<float name="gamma" value="2.2"\s*/>', ""),
        (r'<string name="filterType" value="trilinear"\s*/>', ""),
    ],
}


def shrunk_copy(path, res, edits, tmpdir):
    """A copy of the scene file with its film `res` wide (same aspect) and `edits` applied,
    in `tmpdir`, with a <path> back to the scene's folder for its relative files."""
    text = open(path).read()
    for pat, rep in edits:
        text, n = re.subn(pat, rep, text, flags=re.S)
        if n == 0:
            raise ValueError(f"{path}: edit {pat!r} matched nothing")
    # A film size given through parameters: their defaults are the numbers.
    for dim in ["width", "height"]:
        m = re.search(rf'<integer name="{dim}" value="\$(\w+)"\s*/>', text)
        d = m and re.search(rf'<default name="{m.group(1)}" value="(\d+)"\s*/>', text)
        if d:
            text = text.replace(m.group(0), f'<integer name="{dim}" value="{d.group(1)}"/>')
    w = re.search(r'<integer name="width" value="(\d+)"', text)
    h = re.search(r'<integer name="height" value="(\d+)"', text)
    if w and h:
        W, H = int(w.group(1)), int(h.group(1))
        nh = max(1, round(res * H / W))
        text = text.replace(w.group(0), f'<integer name="width" value="{res}"')
        text = text.replace(h.group(0), f'<integer name="height" value="{nh}"')
    # Relative <path> folders are relative to the original file.
    base = os.path.dirname(os.path.abspath(path))
    text = re.sub(
        r'<path value="([^"/][^"]*)"',
        lambda m: f'<path value="{os.path.normpath(os.path.join(base, m.group(1)))}"',
        text,
    )
    text = re.sub(r"(<scene[^>]*>)", lambda m: m.group(1) + f'\n<path value="{os.path.dirname(os.path.abspath(path))}"/>', text, count=1)
    out = os.path.join(tmpdir, os.path.basename(path))
    open(out, "w").write(text)
    return out


def prepare(rel, res, always_copy=False):
    """The file both renderers read for scene `rel` at `res` pixels wide, and the -D values
    they get: integrator=path (or method=path) where the file has such a parameter; a
    shrunk, edited copy (EDITS) unless the file has its own size parameters and no edits
    (then res/resx/resy are passed instead)."""
    path = rel if os.path.isabs(rel) else os.path.join(REAL, rel)
    ps = params_of(path)
    copied = always_copy or not {"res", "resx", "resy"} & ps or rel in EDITS
    if copied:
        path = shrunk_copy(path, res, EDITS.get(rel, []), tempfile.mkdtemp())
    defs = {k: VOLUMETRIC.get(rel, "path") for k in ["integrator", "method"] if k in ps}
    for k in ["res", "resx", "resy"]:
        # A copy has its film size written in (its size parameters may be unused).
        if k in ps and not copied:
            defs[k] = str(res)
    return path, defs


def params_of(path):
    text = open(path).read()
    return set(re.findall(r'<default\s+name="(\w+)"', text))


def main():
    # Only the comparison needs them: prepare() (used by bench/learned_*.sh) does not.
    import mitsuba as mi
    import numpy as np

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*")
    ap.add_argument("--res", type=int, default=64)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--roulette", default=os.path.join(HERE, "..", "target", "release", "roulette"))
    a = ap.parse_args()
    mi.set_variant("scalar_rgb")
    mi.set_log_level(mi.LogLevel.Error)
    for rel in a.scenes or DEFAULT:
        path, defs = prepare(rel, a.res)
        try:
            scene = mi.load_file(path, **defs)
        except Exception as e:
            print(f"{rel}: Mitsuba cannot load it: {str(e).splitlines()[0][:120]}")
            continue
        # Mitsuba: K runs.
        # The first three channels (a `moment` integrator adds its own).
        mit = [np.array(mi.render(scene, seed=k, spp=a.spp), dtype=np.float64)[..., :3] for k in range(a.runs)]
        h, w, _ = mit[0].shape
        with tempfile.TemporaryDirectory() as tmp:
            ours = []
            for k in range(a.runs):
                out = os.path.join(tmp, f"r{k}.exr")
                cmd = [a.roulette, "render", path, "--spp", str(a.spp), "--seed", str(1000 + k), "--quiet", "-o", out]
                for kk, v in defs.items():
                    cmd += ["-D", f"{kk}={v}"]
                r = subprocess.run(cmd, capture_output=True, text=True)
                if r.returncode != 0:
                    print(f"{rel}: roulette: {r.stderr.strip().splitlines()[-1]}")
                    break
                ours.append(np.array(mi.Bitmap(out), dtype=np.float64)[..., :3])
            if len(ours) != a.runs:
                continue
        if ours[0].shape != mit[0].shape:
            print(f"{rel}: sizes differ: {ours[0].shape} vs {mit[0].shape}")
            continue
        om, mm = np.stack(ours), np.stack(mit)
        mean_o, mean_m = om.reshape(a.runs, -1, 3).mean(1), mm.reshape(a.runs, -1, 3).mean(1)
        se = np.sqrt(mean_o.var(0, ddof=1) / a.runs + mean_m.var(0, ddof=1) / a.runs)
        diff = mean_o.mean(0) - mean_m.mean(0)
        rel_diff = diff / np.maximum(mean_m.mean(0), 1e-9)
        b = 4
        hb, wb = h // b * b, w // b * b
        blk = lambda x: x[:, :hb, :wb].reshape(a.runs, hb // b, b, wb // b, b, 3).mean((2, 4))
        bo, bm = blk(om), blk(mm)
        var = bo.var(0, ddof=1) / a.runs + bm.var(0, ddof=1) / a.runs
        ok = var > 0
        z = (bo.mean(0) - bm.mean(0))[ok] / np.sqrt(var[ok])
        print(
            f"{rel}: {w}x{h}, {a.runs}x{a.spp} spp each: mean roulette {np.round(mean_o.mean(0), 5)} "
            f"Mitsuba {np.round(mean_m.mean(0), 5)}, difference {np.round(100 * rel_diff, 2)}% "
            f"({np.round(diff / np.maximum(se, 1e-12), 1)} SE); blocks mean z² {np.mean(z * z):.2f}, "
            f"|z|>3 {100 * np.mean(np.abs(z) > 3):.1f}%"
        )
        sys.stdout.flush()


if __name__ == "__main__":
    main()
