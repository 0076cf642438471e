"""Same-run benchmark: roulette vs Mitsuba 3 (scalar_rgb and llvm_ad_rgb).

Run (from anywhere; relative paths are taken from the repository root):

    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \
        python3 bench/compare_mitsuba.py [--roulette target/release/roulette] [--baseline OLD_BINARY]
            [--spp 64] [--res 256] [--reps 3] [--max-depth -1] [--json OUT.json]
            [--accel bvh,embree,embree-fast] [--scenes cornell-box,white-room,...]

Scenes, both renderers with the same file, parameters, spp and res:
  cornell-box  scenes/cornell-box.xml (36 triangles), max_depth and rr_depth=5 as given
  white-room   scenes/room.xml, rho=0.95 (long paths), at a quarter of --spp
  dark-room    scenes/room.xml, rho=0.1, le=300 (short paths)
  glass        scenes/glass.xml (a glass sphere: caustics)
  mesh-1M      cornell-mesh.xml + bumpy.ply (~1M triangles), written into a temp
               dir by `ROULETTE bench --write-scenes DIR`
  veach-ajar, living-room
               Bitterli's interiors from ../shared/scenes/real, prepared (film --res
               wide, integrator path, the same edits for both) as
               reference/compare_real_scenes.py prepares them; their own max_depth
               and rr_depth
Roulette runs once per backend of --accel (default: bvh, and embree and embree-fast where
built in; embree-fast is Embree without its robust mode, as Mitsuba 3 sets it).

Method. One Mitsuba worker subprocess per (variant, scene) calls set_variant once,
loads the scene with mi.load_file(scene, spp=, res=, max_depth=, rr_depth=5), does one
untimed warm-up render (for llvm_ad_rgb this includes JIT compilation) and then
renders on request; each timed mi.render is forced to completion with np.array.
Then, for each rep and each scene, interleaved: roulette (a fresh
`ROULETTE render SCENE -D spp= -D res= -D max_depth= -D rr_depth=5 --seed REP --quiet
-o TMP.exr`, time parsed from its stderr line `  time X s, ...`, which excludes scene
loading and BVH build), then scalar_rgb, then llvm_ad_rgb (seed=REP). Scene loading is
excluded for all renderers.

Prints one line per render (seconds, samples/s = pixels*spp / seconds, cpu/wall,
other load, image mean), then two summary tables: render-only (best-of-reps samples/s
per renderer and scene, the ratios of each roulette backend to scalar_rgb and
llvm_ad_rgb, best vs best, same run, and the image means: average of the reps, +- the
spread between reps), and whole process (roulette: the process's wall time, loading and
build included; Mitsuba: load_file + the first render, which includes llvm's JIT).

Contention columns: cpu/wall is the renderer's own CPU time / wall time (about the
core count when it had the machine to itself; for roulette it covers the whole process,
loading included, since only the render part is timed separately). `other` is the CPU
the rest of the machine used meanwhile, in cores, from /proc/stat (0 = idle machine).
"""
import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
VARIANTS = ["scalar_rgb", "llvm_ad_rgb"]


def busy_seconds():
    """Busy CPU seconds of the whole machine so far (all cores), from /proc/stat."""
    with open("/proc/stat") as f:
        fields = f.readline().split()[1:]
    v = [int(x) for x in fields]
    # user nice system idle iowait irq softirq steal (guest is counted in user)
    busy = v[0] + v[1] + v[2] + v[5] + v[6] + (v[7] if len(v) > 7 else 0)
    return busy / os.sysconf("SC_CLK_TCK")


# ---------------------------------------------------------------- Mitsuba worker
def worker(variant, scene_path, spp, params):
    """Runs in a subprocess: one variant, one scene. Protocol on stdin/stdout: JSON lines."""
    import mitsuba as mi
    import numpy as np

    mi.set_variant(variant)
    import drjit as dr

    out = sys.stdout
    sys.stdout = sys.stderr  # keep Mitsuba's own chatter off the protocol channel

    def send(obj):
        out.write(json.dumps(obj) + "\n")
        out.flush()

    try:
        t0 = time.perf_counter()
        scene = mi.load_file(scene_path, **params)
        load_s = time.perf_counter() - t0
        tris = int(sum(s.face_count() for s in scene.shapes() if hasattr(s, "face_count")))
        t0 = time.perf_counter()
        np.array(mi.render(scene, seed=1000, spp=spp))  # warm-up (JIT for llvm)
        warm_s = time.perf_counter() - t0
    except Exception as e:  # report, don't hang the parent
        send({"error": f"{type(e).__name__}: {e}"})
        return
    send({"ready": True, "load_s": load_s, "warmup_s": warm_s, "triangles": tris,
          "threads": dr.thread_count(), "mitsuba": mi.__version__, "drjit": dr.__version__})
    for line in sys.stdin:
        req = json.loads(line)
        if req.get("quit"):
            break
        b0, c0, t0 = busy_seconds(), time.process_time(), time.perf_counter()
        img = np.array(mi.render(scene, seed=int(req["seed"]), spp=spp))
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        other = max(0.0, (busy_seconds() - b0 - cpu) / wall)
        send({"seconds": wall, "cpu_wall": cpu / wall, "other": other,
              "mean": [float(x) for x in img.reshape(-1, img.shape[-1])[:, :3].mean(0)]})


class Worker:
    def __init__(self, variant, scene):
        self.variant = variant
        self.p = subprocess.Popen(
            [sys.executable, os.path.abspath(__file__), "--worker", variant, scene["path"],
             "--spp", str(scene["spp"]), "--params", json.dumps(scene["params"])],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self.info = None

    def wait_ready(self):
        line = self.p.stdout.readline()
        if not line:
            self.info = {"error": f"worker exited with status {self.p.wait()}"}
        else:
            self.info = json.loads(line)
        return self.info

    def render(self, seed):
        self.p.stdin.write(json.dumps({"seed": seed}) + "\n")
        self.p.stdin.flush()
        line = self.p.stdout.readline()
        if not line:
            raise RuntimeError(f"{self.variant} worker died (status {self.p.wait()})")
        return json.loads(line)

    def close(self):
        if self.p.poll() is None:
            try:
                self.p.stdin.write(json.dumps({"quit": True}) + "\n")
                self.p.stdin.close()
            except BrokenPipeError:
                pass
            self.p.wait()


# ---------------------------------------------------------------- roulette
TIME_RE = re.compile(r"^\s*time ([0-9.eE+-]+) s,", re.M)
MEAN_RE = re.compile(r"image mean \(linear RGB\): (\S+) (\S+) (\S+)")
STDERR_RE = re.compile(r"image mean \(linear RGB\):.*\(standard error (\S+) (\S+) (\S+)\)")  # newer builds
TRIS_RE = re.compile(r"(\d+) triangles")


def run_roulette(exe, scene, accel, seed, out_exr):
    cmd = [exe, "render", scene["path"], "--spp", str(scene["spp"]), "--seed", str(seed),
           "--accel", accel, "--quiet", "-o", out_exr]
    for k, v in scene["params"].items():
        cmd += ["-D", f"{k}={v}"]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    b0, t0 = busy_seconds(), time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    b1 = busy_seconds()
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise RuntimeError(f"roulette failed ({p.returncode}): {' '.join(cmd)}\n{p.stderr}")
    text = p.stderr + p.stdout
    m = TIME_RE.search(text)
    mm = MEAN_RE.search(text)
    mt = TRIS_RE.search(text)
    se = STDERR_RE.search(text)
    if not m or not mm:
        raise RuntimeError(f"could not parse roulette output:\n{text}")
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return {"seconds": float(m.group(1)), "process_wall": wall, "cpu_wall": cpu / wall,
            "other": max(0.0, (b1 - b0 - cpu) / wall),
            "mean": [float(mm.group(i)) for i in (1, 2, 3)],
            "mean_stderr": [float(se.group(i)) for i in (1, 2, 3)] if se else None,
            "triangles": int(mt.group(1)) if mt else None}


# ---------------------------------------------------------------- main
def fmt_mean(means):
    """'r g b' averaged over reps, with the largest per-channel spread (max-min) between reps."""
    n = len(means)
    avg = [sum(m[c] for m in means) / n for c in range(3)]
    spread = max(max(m[c] for m in means) - min(m[c] for m in means) for c in range(3))
    return f"{avg[0]:.4f} {avg[1]:.4f} {avg[2]:.4f} (±{spread:.4f})", avg


SCENE_NAMES = ["cornell-box", "white-room", "dark-room", "glass", "mesh-1M", "veach-ajar", "living-room"]


def scene_list(args, tmp):
    """(name, {path, params for both renderers, spp}) of each scene asked for."""
    common = {"res": str(args.res), "max_depth": str(args.max_depth), "rr_depth": "5"}
    scenes = {
        "cornell-box": (os.path.join(REPO, "scenes", "cornell-box.xml"), common, args.spp),
        "white-room": (os.path.join(REPO, "scenes", "room.xml"), {**common, "rho": "0.95"}, max(1, args.spp // 4)),
        "dark-room": (os.path.join(REPO, "scenes", "room.xml"), {**common, "rho": "0.1", "le": "300"}, args.spp),
        "glass": (os.path.join(REPO, "scenes", "glass.xml"), common, args.spp),
        "mesh-1M": (os.path.join(tmp, "cornell-mesh.xml"), common, args.spp),
    }
    real = {"veach-ajar": "bitterli-veach-ajar/scene.xml", "living-room": "bitterli-living-room/scene.xml"}
    out = []
    for name in args.scenes.split(","):
        if name in scenes:
            path, params, spp = scenes[name]
        elif name in real:
            import importlib.util
            spec = importlib.util.spec_from_file_location(
                "compare_real", os.path.join(REPO, "reference", "compare_real_scenes.py"))
            cr = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(cr)
            path, params = cr.prepare(real[name], args.res, always_copy=True)
            spp = args.spp
        else:
            sys.exit(f"--scenes: unknown scene {name} (known: {', '.join(SCENE_NAMES)})")
        out.append((name, {"path": path, "params": dict(params), "spp": spp}))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--roulette", default="target/release/roulette")
    ap.add_argument("--baseline", help="a second roulette binary, run right after the first in every rep "
                    "(columns baseline-BACKEND), so that the two compare within one run")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--max-depth", type=int, default=-1)
    ap.add_argument("--scenes", default=",".join(SCENE_NAMES))
    ap.add_argument("--accel", default=None, help="roulette backends, comma-separated (default: bvh and, "
                    "where built in, embree and embree-fast)")
    ap.add_argument("--json", help="also write all measurements to this JSON file")
    ap.add_argument("--worker", nargs=2, metavar=("VARIANT", "SCENE"), help=argparse.SUPPRESS)
    ap.add_argument("--params", default="{}", help=argparse.SUPPRESS)
    args = ap.parse_args()

    if args.worker:
        worker(args.worker[0], args.worker[1], args.spp, json.loads(args.params))
        return

    exe = args.roulette if os.path.isabs(args.roulette) else os.path.join(REPO, args.roulette)
    if not os.path.exists(exe):
        exe = shutil.which(args.roulette) or exe
    if args.accel is None:
        # A real (tiny) render: `--help` would exit 0 before --accel is checked.
        probe_out = os.path.join(tempfile.mkdtemp(prefix="compare_probe_"), "p.exr")
        probe = subprocess.run([exe, "--accel", "embree", "render", "builtin:cornell-box", "-D", "res=2",
                                "--spp", "1", "--quiet", "-o", probe_out], capture_output=True, text=True)
        args.accel = "bvh,embree,embree-fast" if probe.returncode == 0 else "bvh"
    backends = args.accel.split(",")
    # (column, binary, backend) of every roulette render of a rep.
    rrs = [(f"roulette-{b}", exe, b) for b in backends]
    if args.baseline:
        base = args.baseline if os.path.isabs(args.baseline) else os.path.join(REPO, args.baseline)
        rrs += [(f"baseline-{b}", base, b) for b in backends]
    tmp = tempfile.mkdtemp(prefix="compare_mitsuba_")
    out_exr = os.path.join(tmp, "x.exr")
    try:
        w = subprocess.run([exe, "bench", "--write-scenes", tmp], capture_output=True, text=True)
        if w.returncode != 0:
            sys.exit(f"{exe} bench --write-scenes failed:\n{w.stderr}")
        scenes = scene_list(args, tmp)
        ver = subprocess.run([exe, "--version"], capture_output=True, text=True).stdout.strip()
        print(f"{ver} ({exe}); python {sys.version.split()[0]}; os.cpu_count()={os.cpu_count()}; "
              f"DRJIT_LIBLLVM_PATH={os.environ.get('DRJIT_LIBLLVM_PATH', '(unset)')}")
        print(f"spp={args.spp} res={args.res} max_depth={args.max_depth} reps={args.reps}; "
              f"roulette backends {backends}", flush=True)

        # Start Mitsuba workers one at a time (loading + warm-up), so they don't compete.
        workers = {}
        for sname, sc in scenes:
            for v in VARIANTS:
                wk = Worker(v, sc)
                info = wk.wait_ready()
                workers[(sname, v)] = wk
                if "error" in info:
                    print(f"  {v:12s} {sname:12s} FAILED to load/warm up: {info['error']}", flush=True)
                else:
                    print(f"  {v:12s} {sname:12s} mitsuba {info['mitsuba']} drjit {info['drjit']} "
                          f"threads={info['threads']} triangles={info['triangles']} "
                          f"load {info['load_s']:.2f} s, warm-up {info['warmup_s']:.2f} s", flush=True)

        names = [c for c, _, _ in rrs] + VARIANTS
        results = {s: {k: [] for k in names} for s, _ in scenes}
        tris, pixels = {}, {}
        for rep in range(args.reps):
            for sname, sc in scenes:
                runs = []
                for col, binary, b in rrs:
                    r = run_roulette(binary, sc, b, rep, out_exr)
                    tris[sname] = r["triangles"]
                    results[sname][col].append(r)
                    runs.append((col, r))
                for v in VARIANTS:
                    wk = workers[(sname, v)]
                    if "error" in wk.info:
                        continue
                    m = wk.render(rep)
                    results[sname][v].append(m)
                    runs.append((v, m))
                # The image size from roulette's EXR of the scene (real scenes keep their aspect).
                pixels[sname] = exr_pixels(out_exr)
                n = pixels[sname] * sc["spp"]
                for name, m in runs:
                    print(f"rep {rep} {sname:12s} {name:15s} {m['seconds']:7.3f} s "
                          f"{n / m['seconds'] / 1e6:6.3f} M samples/s  cpu/wall {m['cpu_wall']:.2f} "
                          f"other {m['other']:.2f}  mean {' '.join(f'{x:.4f}' for x in m['mean'])}"
                          + (f" (stderr {' '.join(f'{x:.1e}' for x in m['mean_stderr'])})"
                             if m.get("mean_stderr") else ""),
                          flush=True)
        for wk in workers.values():
            wk.close()

        # Summary
        print()
        print(f"render only: best of {args.reps} reps, samples/s = pixels·spp / render seconds "
              f"(M = 10^6); image mean = average over reps (± max spread between reps)")
        rcols = [c for c, _, _ in rrs]
        print("| scene | spp | triangles | " + " | ".join(rcols + VARIANTS) + " | "
              + " | ".join(f"{c}/{v}" for c in rcols for v in VARIANTS) + " | "
              + " | ".join(f"mean {c}" for c in names) + " |")
        print("|---|---:|---:|" + "---:|" * (len(names) + len(rcols) * len(VARIANTS)) + "---|" * len(names))
        summary = {}
        for sname, sc in scenes:
            n = pixels[sname] * sc["spp"]
            best, means = {}, {}
            for name, runs in results[sname].items():
                if runs:
                    best[name] = n / min(m["seconds"] for m in runs)
                    means[name] = fmt_mean([m["mean"] for m in runs])[0]
            def cell(name):
                return f"{best[name] / 1e6:.3f} M" if name in best else "failed"
            def ratio(a, b):
                return f"{best[a] / best[b]:.2f}×" if a in best and b in best else "–"
            print(f"| {sname} | {sc['spp']} | {tris.get(sname)} | " + " | ".join(cell(c) for c in names) + " | "
                  + " | ".join(ratio(c, v) for c in rcols for v in VARIANTS) + " | "
                  + " | ".join(means.get(c, "–") for c in names) + " |")
            summary[sname] = {"best_samples_per_s": best, "means": means}
            if args.baseline:
                print(f"|   {sname}: roulette / baseline samples/s, same run: "
                      + ", ".join(f"{b} {ratio(f'roulette-{b}', f'baseline-{b}')}" for b in backends) + " |")
        print()
        print("whole process, best of reps: roulette = its process's wall time (parse, load, build, "
              "render, write); Mitsuba = load_file + first render (llvm: with its JIT)")
        print("| scene | " + " | ".join(names) + " | " + " | ".join(f"{c}/{v}" for c in rcols for v in VARIANTS) + " |")
        print("|---|" + "---:|" * (len(names) + len(rcols) * len(VARIANTS)))
        for sname, _ in scenes:
            whole = {}
            for c in rcols:
                if results[sname][c]:
                    whole[c] = min(m["process_wall"] for m in results[sname][c])
            for v in VARIANTS:
                info = workers[(sname, v)].info
                if "error" not in info:
                    whole[v] = info["load_s"] + info["warmup_s"]
            cells = [f"{whole[c]:.2f} s" if c in whole else "–" for c in names]
            ratios = [f"{whole[v] / whole[c]:.2f}×" if c in whole and v in whole else "–" for c in rcols for v in VARIANTS]
            print(f"| {sname} | " + " | ".join(cells + ratios) + " |")
            summary[sname]["whole_process_s"] = whole
        cw = {sname: {name: [round(m["cpu_wall"], 2) for m in runs]
                      for name, runs in results[sname].items()} for sname, _ in scenes}
        print(f"cpu/wall per rep: {cw}")
        if args.json:
            with open(args.json, "w") as f:
                json.dump({"args": vars(args), "roulette_version": ver, "triangles": tris,
                           "workers": {f"{s}/{v}": wk.info for (s, v), wk in workers.items()},
                           "results": results, "summary": summary}, f, indent=1)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def exr_pixels(path):
    """Width × height of an EXR (from its dataWindow attribute)."""
    import struct
    data = open(path, "rb").read(1 << 16)
    k = data.index(b"dataWindow\x00box2i\x00")
    x0, y0, x1, y1 = struct.unpack("<4i", data[k + 21: k + 37])
    return (x1 - x0 + 1) * (y1 - y0 + 1)


if __name__ == "__main__":
    main()
