"""The Python render's speed against the command line's, measured side by side in one run.

    bash python/test.sh            # once: builds the package into target/python-venv
    target/python-venv/bin/python bench/python_speed.py [--repeats 5]

For each scene, alternately: `roulette render … --stats` (the render time it reports, and the
whole process) and `Scene.render(…, stats=True)` on a scene loaded once (the same render time,
and the whole call). Prints the medians and the ratio Python/CLI of render time; both
render the same pixels (python/tests/test_render.py checks them bit for bit).
"""
import argparse
import json
import os
import pathlib
import statistics
import subprocess
import tempfile
import time

import roulette

REPO = pathlib.Path(__file__).resolve().parents[1]
CASES = [
    ("builtin:cornell-box", {"res": "256"}, 64),
    ("builtin:white-room", {"res": "256"}, 16),
]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--bin", default=str(REPO / "target" / "release" / "roulette"))
    a = ap.parse_args()
    print(f"{'scene':<22}{'spp':>5}{'CLI render s':>14}{'Py render s':>13}{'ratio':>8}"
          f"{'CLI process s':>15}{'Py call s':>11}")
    with tempfile.TemporaryDirectory() as d:
        for source, defines, spp in CASES:
            scene = roulette.load(source, defines)
            cli, py, cli_wall, py_wall = [], [], [], []
            for _ in range(a.repeats):
                args = [a.bin, "render", source, "--spp", str(spp), "--quiet", "-o", "x.exr",
                        "--stats", "s.json"] + [x for k, v in defines.items() for x in ("-D", f"{k}={v}")]
                t0 = time.perf_counter()
                subprocess.run(args, cwd=d, check=True, capture_output=True)
                cli_wall.append(time.perf_counter() - t0)
                cli.append(json.load(open(os.path.join(d, "s.json")))["seconds"])
                t0 = time.perf_counter()
                _, st = scene.render(spp=spp, stats=True)
                py_wall.append(time.perf_counter() - t0)
                py.append(st["seconds"])
            m = statistics.median
            print(f"{source:<22}{spp:>5}{m(cli):>14.3f}{m(py):>13.3f}{m(py) / m(cli):>8.3f}"
                  f"{m(cli_wall):>15.3f}{m(py_wall):>11.3f}")


if __name__ == "__main__":
    main()
