"""Mitsuba 3's `principled` BSDF at fixed points, for roulette's point test
(src/bsdf/tests.rs, `principled_matches_mitsuba_point_by_point`).

    pip install mitsuba numpy
    python3 reference/make_principled_points.py      # writes reference/principled-points.json

For each parameter set below (every feature alone and together, textures aside), 16
direction pairs (viewer direction wi and light direction wo in Mitsuba's names: both above,
wo below, wi below) drawn with a fixed seed: Mitsuba 3.9.1 scalar_rgb's eval (f·|cos θo|,
RGB) and pdf. Rows: {"params", "wi", "wo", "eval", "pdf"}.
"""
import json
import os

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")
HERE = os.path.dirname(os.path.abspath(__file__))

CONFIGS = [
    {},
    {"base_color": [0.8, 0.3, 0.1], "roughness": 0.3},
    {"base_color": [0.8, 0.3, 0.1], "roughness": 0.3, "metallic": 0.7},
    {"base_color": [0.8, 0.3, 0.1], "roughness": 0.3, "spec_tint": 0.6},
    {"base_color": [0.8, 0.3, 0.1], "roughness": 0.3, "metallic": 0.4, "spec_tint": 0.6, "specular": 0.8},
    {"base_color": [0.2, 0.6, 0.9], "roughness": 0.6, "sheen": 0.7},
    {"base_color": [0.2, 0.6, 0.9], "roughness": 0.6, "sheen": 0.7, "sheen_tint": 0.5},
    {"base_color": [0.2, 0.6, 0.9], "roughness": 0.6, "flatness": 0.5},
    {"base_color": [0.2, 0.6, 0.9], "roughness": 0.4, "clearcoat": 0.8, "clearcoat_gloss": 0.6},
    {"base_color": [0.2, 0.6, 0.9], "roughness": 0.4, "anisotropic": 0.7},
    {"base_color": [0.9, 0.9, 0.9], "roughness": 0.2, "spec_trans": 0.8, "eta": 1.5},
    {"base_color": [0.9, 0.5, 0.9], "roughness": 0.3, "spec_trans": 0.5, "metallic": 0.2, "spec_tint": 0.3},
    {"base_color": [1.0, 1.0, 1.0], "metallic": 0.7, "specular": 0.6, "roughness": 0.2, "spec_tint": 0.4,
     "anisotropic": 0.5, "sheen": 0.3, "sheen_tint": 0.2, "clearcoat": 0.6, "clearcoat_gloss": 0.3, "spec_trans": 0.4},
    {"base_color": [0.5, 0.2, 0.1], "roughness": 0.05},
    {"base_color": [0.5, 0.2, 0.1], "roughness": 0.5, "diffuse_reflectance_sampling_rate": 2.0,
     "clearcoat_sampling_rate": 0.5, "clearcoat": 0.5},
    # The staircase's floor.
    {"base_color": [0.6, 0.5, 0.4], "metallic": 0.745455, "roughness": 0.5, "sheen_tint": 0.5,
     "clearcoat_gloss": 0.173205, "specular": 0.5},
]


def main():
    rng = np.random.default_rng(7)

    def direction(z_sign):
        v = rng.normal(size=3)
        v /= np.linalg.norm(v)
        v[2] = z_sign * max(abs(v[2]), 0.05)
        return v / np.linalg.norm(v)

    rows = []
    for params in CONFIGS:
        d = {"type": "principled"}
        for k, v in params.items():
            d[k] = {"type": "rgb", "value": v} if k == "base_color" else float(v)
        bsdf = mi.load_dict(d)
        for k in range(16):
            # Mostly both above; then the light below, then the viewer below.
            wi = direction(1 if k < 13 else -1)
            wo = direction(1 if k < 10 or k >= 15 else -1)
            si = mi.SurfaceInteraction3f()
            si.wi = mi.Vector3f(*wi)
            si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
            si.n = mi.Vector3f(0, 0, 1)
            ctx = mi.BSDFContext()
            f = bsdf.eval(ctx, si, mi.Vector3f(*wo))
            p = bsdf.pdf(ctx, si, mi.Vector3f(*wo))
            rows.append({"params": params, "wi": [float(x) for x in wi], "wo": [float(x) for x in wo],
                         "eval": [float(f[0]), float(f[1]), float(f[2])], "pdf": float(p)})
    out = os.path.join(HERE, "principled-points.json")
    with open(out, "w") as fh:
        json.dump({"mitsuba": mi.__version__, "variant": "scalar_rgb", "rows": rows}, fh, indent=0)
    print(f"wrote {out}: {len(rows)} points")


if __name__ == "__main__":
    main()
