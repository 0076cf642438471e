"""Writes the small test images of reference/scenes/textures.xml (run once; they are committed):
an 8-bit sRGB PNG of coloured stripes and blocks, a JPEG photo-like gradient, and a grey PNG
used raw as a roughness map. Needs numpy and mitsuba (for its image writers).

    python3 reference/make_texture_images.py
"""
import os

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")
HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "scenes")

rng = np.random.default_rng(7)
# 12×8 blocks of random saturated colours (an asymmetric pattern: flips and shifts show).
blocks = (rng.random((8, 12, 3)) ** 0.5 * 255).astype(np.uint8)
blocks[0, 0] = [255, 255, 255]
blocks[0, 1] = [255, 0, 0]
mi.Bitmap(blocks).write(os.path.join(HERE, "tex-blocks.png"))

# 64×48 smooth colour gradient with rings, as a JPEG (quality 95).
y, x = np.mgrid[0:48, 0:64]
r = np.hypot(x - 30, y - 24)
img = np.stack([x / 63, y / 47, 0.5 + 0.5 * np.cos(r / 5)], axis=-1)
mi.Bitmap((img * 255).astype(np.uint8)).write(os.path.join(HERE, "tex-gradient.jpg"), quality=95)

# 16×16 grey roughness map in [0.02, 0.5], stored linearly (read with raw=true).
g = 0.02 + 0.48 * ((x[:16, :16] // 4 + y[:16, :16] // 4) % 3) / 2
mi.Bitmap((g[..., None] * 255).astype(np.uint8), mi.Bitmap.PixelFormat.Y).write(os.path.join(HERE, "tex-roughness.png"))

# The JPEG as Mitsuba (libjpeg) decodes it, stored losslessly: src/texture/load.rs tests
# roulette's decoder (zune-jpeg) against it.
dec = np.array(mi.Bitmap(os.path.join(HERE, "tex-gradient.jpg")))
mi.Bitmap(dec).write(os.path.join(HERE, "tex-gradient-libjpeg.png"))

# 32×32 tangent-space normal map of sinusoidal ridges along u (tilts up to ~35°), stored as
# 8-bit 0.5·(n + 1), read with raw=true (reference/scenes/normalmap.xml).
yy, xx = np.mgrid[0:32, 0:32]
tilt = 0.7 * np.sin(2 * np.pi * xx / 16)
n = np.stack([tilt, 0.3 * np.cos(2 * np.pi * yy / 32), np.ones_like(tilt)], axis=-1)
n /= np.linalg.norm(n, axis=-1, keepdims=True)
mi.Bitmap(np.round((n * 0.5 + 0.5) * 255).astype(np.uint8)).write(os.path.join(HERE, "tex-normals.png"))

# 32×32 grey height field of smooth bumps (raw, bilinear) for reference/scenes/bumpmap.xml.
hgt = 0.5 + 0.25 * np.sin(2 * np.pi * xx / 16) * np.cos(2 * np.pi * yy / 16) + 0.2 * np.sin(2 * np.pi * (xx + yy) / 32)
mi.Bitmap((np.clip(hgt, 0, 1)[..., None] * 255).round().astype(np.uint8), mi.Bitmap.PixelFormat.Y).write(os.path.join(HERE, "tex-height.png"))
