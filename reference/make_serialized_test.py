"""Writes reference/scenes/two-shapes.serialized, the test file of src/scene/meshio.rs's
serialized reader, with numpy and zlib (independently of roulette), and checks that
Mitsuba 3 reads it as intended. Shape 0 (format version 4, named, double precision, with
normals and texture coordinates): one quad in z = 0; shape 1 (single precision, no normals,
face normals flagged): one triangle.

    python3 reference/make_serialized_test.py
"""
import os
import struct
import zlib

import numpy as np

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "scenes", "two-shapes.serialized")


def shape(flags, name, pos, nrm, uv, idx, double):
    fl = "<%dd" if double else "<%df"
    body = struct.pack("<I", flags) + name.encode() + b"\0"
    body += struct.pack("<QQ", len(pos), len(idx))
    body += struct.pack(fl % (3 * len(pos)), *np.ravel(pos))
    if nrm is not None:
        body += struct.pack(fl % (3 * len(nrm)), *np.ravel(nrm))
    if uv is not None:
        body += struct.pack(fl % (2 * len(uv)), *np.ravel(uv))
    body += struct.pack("<%dI" % (3 * len(idx)), *np.ravel(idx))
    return struct.pack("<HH", 0x041C, 4) + zlib.compress(body)


quad = shape(
    0x0001 | 0x0002 | 0x2000,
    "quad",
    [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]],
    [[0, 0, 1]] * 4,
    [[0, 0], [1, 0], [1, 1], [0, 1]],
    [[0, 1, 2], [0, 2, 3]],
    True,
)
tri = shape(0x0010 | 0x1000, "tri", [[0, 0, 1], [2, 0, 1], [0, 3, 1]], None, None, [[0, 1, 2]], False)
data = quad + tri + struct.pack("<QQ", 0, len(quad)) + struct.pack("<I", 2)
open(OUT, "wb").write(data)

try:
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    for i, (nv, nf) in enumerate([(4, 2), (3, 1)]):
        m = mi.load_dict({"type": "serialized", "filename": OUT, "shape_index": i})
        assert (m.vertex_count(), m.face_count()) == (nv, nf), (m.vertex_count(), m.face_count())
        print(i, np.array(m.vertex_positions_buffer()).reshape(-1, 3).tolist(), m.surface_area())
except ImportError:
    print("mitsuba is not installed: the file was written but not checked")
