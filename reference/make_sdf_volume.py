"""Writes reference/scenes/torus-sdf.vol: a torus's signed distance sampled on a 24³ grid, in
Mitsuba's binary volume format (the `sdfgrid` shape's input), for the sdfgrid agreement test.

    python3 reference/make_sdf_volume.py

The grid covers [0, 1]³ (sdfgrid's object space): a torus about the grid's centre with major
radius 0.3 and minor radius 0.12, its axis tilted so that the surface crosses voxels at
every angle. Values are in object units (negative inside). Format (Mitsuba's
`VolumeGrid`): 'VOL', version 3, int32 encoding 1 (float32), int32 x, y, z resolution,
int32 channel count 1, six float32 bounds, then the values with x fastest.
"""
import os
import struct

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    n = 24
    c = (np.arange(n) / (n - 1)).astype(np.float64)
    z, y, x = np.meshgrid(c, c, c, indexing="ij")
    p = np.stack([x - 0.5, y - 0.5, z - 0.5], axis=-1)
    a = np.radians(30.0)
    rot = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    q = p @ rot.T
    ring = np.sqrt(q[..., 0] ** 2 + q[..., 1] ** 2) - 0.3
    d = np.sqrt(ring**2 + q[..., 2] ** 2) - 0.12
    out = os.path.join(HERE, "scenes", "torus-sdf.vol")
    with open(out, "wb") as f:
        f.write(b"VOL" + bytes([3]))
        f.write(struct.pack("<iiiii", 1, n, n, n, 1))
        f.write(struct.pack("<6f", 0, 0, 0, 1, 1, 1))
        f.write(d.astype("<f4").tobytes())
    print(f"wrote {out}: {n}³, values {d.min():.3f} … {d.max():.3f}")


if __name__ == "__main__":
    main()
