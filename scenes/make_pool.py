#!/usr/bin/env python3
"""Writes scenes/pool-water.ply, the water surface of scenes/pool.xml: a square sheet over
[-1, 1]² at height 0 (the scene places it), its height a sum of four sines (amplitude
~0.012, wavelengths 0.2-0.5), with the exact normals of that height field. Deterministic
(no random numbers): run it again and the file is the same bytes.

    python3 scenes/make_pool.py [N]     # N × N vertices, default 96
"""
import math
import os
import struct
import sys

# (amplitude, wave vector x, wave vector z, phase)
WAVES = [
    (0.0050, 2 * math.pi / 0.45, 2 * math.pi / 1.3, 0.3),
    (0.0040, -2 * math.pi / 0.9, 2 * math.pi / 0.35, 1.7),
    (0.0025, 2 * math.pi / 0.22, 2 * math.pi / 0.6, 4.1),
    (0.0020, -2 * math.pi / 0.3, -2 * math.pi / 0.25, 2.6),
]


def height(x, z):
    h, dx, dz = 0.0, 0.0, 0.0
    for a, kx, kz, ph in WAVES:
        s = kx * x + kz * z + ph
        h += a * math.sin(s)
        c = a * math.cos(s)
        dx += c * kx
        dz += c * kz
    return h, dx, dz


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 96
    verts = []
    for j in range(n):
        z = -1.0 + 2.0 * j / (n - 1)
        for i in range(n):
            x = -1.0 + 2.0 * i / (n - 1)
            h, dx, dz = height(x, z)
            # The normal of y = h(x, z), pointing up (out of the water).
            nx, ny, nz = -dx, 1.0, -dz
            inv = 1.0 / math.sqrt(nx * nx + ny * ny + nz * nz)
            verts.append((x, h, z, nx * inv, ny * inv, nz * inv))
    faces = []
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            b, c, d = a + 1, a + n, a + n + 1
            # Counter-clockwise seen from above (+y), so the face normals point up too.
            faces.append((a, c, b))
            faces.append((b, c, d))
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "pool-water.ply")
    with open(path, "wb") as f:
        f.write(
            (
                "ply\nformat binary_little_endian 1.0\n"
                "comment water surface of scenes/pool.xml, written by scenes/make_pool.py\n"
                f"element vertex {len(verts)}\n"
                "property float x\nproperty float y\nproperty float z\n"
                "property float nx\nproperty float ny\nproperty float nz\n"
                f"element face {len(faces)}\n"
                "property list uchar int vertex_indices\nend_header\n"
            ).encode()
        )
        for v in verts:
            f.write(struct.pack("<6f", *v))
        for t in faces:
            f.write(struct.pack("<B3i", 3, *t))
    print(f"wrote {path}: {len(verts)} vertices, {len(faces)} triangles")


if __name__ == "__main__":
    main()
