"""The Python render is the command line's render: same pixels, channels and statistics."""

import json
import math
import os
import signal
import threading
import time

import numpy as np
import pytest

import roulette
from conftest import run_cli

ALL_AOVS = "albedo,normal,depth,position,sample_count"
# Statistics that depend on the clock, not on the render.
TIMING = {"seconds", "samples_per_second", "rays_per_second"}


def same_bits(a, b):
    a, b = np.asarray(a, dtype="<f4"), np.asarray(b, dtype="<f4")
    return a.shape == b.shape and np.array_equal(a.view("<u4"), b.view("<u4"))


def without_timing(stats):
    s = {k: v for k, v in stats.items() if k not in TIMING}
    if "learned" in s:
        s["learned"] = dict(s["learned"])
        s["learned"].pop("bookkeeping_seconds")
        s["learned"]["iterations"] = [{k: v for k, v in it.items() if "seconds" not in k}
                                      for it in s["learned"]["iterations"]]
    return s


@pytest.mark.parametrize("termination,extra", [
    ("rr:albedo", []),
    ("cutoff:3", ["--dielectric", "split:2"]),
    ("ears", []),
])
def test_same_pixels_channels_and_stats_as_the_command_line(cli, tmp_path, termination, extra):
    args = ["render", "-D", "res=24", "--spp", "8", "--seed", "3", "--termination", termination,
            "-o", "a.exr", "--stats", "s.json", "--quiet", "--aov", ALL_AOVS, *extra]
    run_cli(cli, args, tmp_path)
    exr = roulette.read_exr(tmp_path / "a.exr")
    kw = {"dielectric": "split:2"} if extra else {}
    img, chans, stats = roulette.render("builtin:cornell-box", spp=8, seed=3, termination=termination,
                                        defines={"res": 24}, aovs=ALL_AOVS, stats=True, **kw)
    assert img.dtype == np.float32 and img.shape == (24, 24, 3)
    assert same_bits(img, roulette.rgb(exr))
    assert same_bits(chans["albedo"], roulette.rgb(exr, "albedo."))
    for name, base in [("N.X", "N"), ("P.Z", "P")]:
        k = "XYZ".index(name[-1])
        assert same_bits(chans[base][..., k], exr[name])
    assert same_bits(chans["depth"], exr["depth.T"])
    assert np.all(chans["sample_count"] == 8)
    with open(tmp_path / "s.json") as f:
        cli_stats = json.load(f)
    assert without_timing(stats) == without_timing(cli_stats)


def test_each_backend_is_the_command_lines(cli, tmp_path):
    # accel= picks the backend as --accel does: the same pixels as the command line with it.
    try:
        has_embree = roulette.load("builtin:cornell-box", accel="embree").accel == "embree"
    except roulette.RouletteError:  # built without Embree
        has_embree = False
    backends = ["bvh"] + (["embree"] if has_embree else [])
    if not os.environ.get("ROULETTE_ACCEL"):
        # The default, auto, traces the Cornell box's 36 triangles with the BVH.
        assert roulette.load("builtin:cornell-box").accel == "bvh"
    for accel in backends:
        run_cli(cli, ["--accel", accel, "render", "-D", "res=16", "--spp", "4", "--seed", "2",
                      "-o", f"{accel}.exr", "--quiet"], tmp_path)
        scene = roulette.load("builtin:cornell-box", {"res": 16}, accel=accel)
        assert scene.accel == accel
        img = scene.render(spp=4, seed=2)
        assert same_bits(img, roulette.rgb(roulette.read_exr(tmp_path / f"{accel}.exr")))
    with pytest.raises(roulette.RouletteError, match="accel=kd-tree: expected auto, bvh, embree or embree-fast"):
        roulette.load("builtin:cornell-box", accel="kd-tree")


def test_a_loaded_scene_renders_with_any_option(tmp_path):
    scene = roulette.load("builtin:cornell-box", defines={"res": "16"})
    assert (scene.width, scene.height, scene.termination) == (16, 16, "rr:mitsuba")
    seen = {}
    for spec in ["rr:mitsuba", "rr:throughput", "cutoff:5"]:
        img, stats = scene.render(spp=4, seed=0, termination=spec, stats=True)
        assert stats["scene_termination"].startswith(spec.split(",")[0])
        assert np.isfinite(img).all()
        seen[spec] = img
    # Reusing a scene is rendering it afresh: the same call gives the same image.
    assert same_bits(scene.render(spp=4, seed=0, termination="cutoff:5"), seen["cutoff:5"])
    # Threads change the speed, never the image.
    assert same_bits(scene.render(spp=4, seed=0, threads=1), scene.render(spp=4, seed=0, threads=2))


def test_the_sampler_is_the_command_lines(cli, tmp_path):
    # sampler= picks the sampler as --sampler does; sobol is another image of the same scene.
    scene = roulette.load("builtin:cornell-box", {"res": 16})
    imgs = {}
    for kind in ["independent", "sobol"]:
        run_cli(cli, ["render", "-D", "res=16", "--spp", "16", "--seed", "2", "--sampler", kind,
                      "-o", f"{kind}.exr", "--quiet"], tmp_path)
        img, stats = scene.render(spp=16, seed=2, sampler=kind, stats=True)
        assert stats["sampler"] == kind
        assert same_bits(img, roulette.rgb(roulette.read_exr(tmp_path / f"{kind}.exr")))
        imgs[kind] = img
    assert same_bits(imgs["independent"], scene.render(spp=16, seed=2))
    assert not same_bits(imgs["independent"], imgs["sobol"])
    with pytest.raises(roulette.RouletteError, match=r"^sampler=halton: not a sampler; valid ones are independent, sobol"):
        scene.render(sampler="halton")


def test_bad_input_raises_the_command_lines_message(cli, tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text('<scene version="3.0.0">\n  <shape type="sphere">\n    <float name="radius" value="1"\n</scene>\n')
    p = run_cli(cli, ["render", str(bad)], tmp_path, check=False)
    assert p.returncode == 2
    message = p.stderr.strip().splitlines()[-1].removeprefix("error: ")
    with pytest.raises(roulette.RouletteError) as e:
        roulette.load(bad)
    assert str(e.value) == message and "bad.xml:" in message
    with pytest.raises(roulette.RouletteError, match="no such file|cannot read"):
        roulette.load(tmp_path / "missing.xml")
    scene = roulette.load("builtin:cornell-box", defines={"res": 8})
    with pytest.raises(roulette.RouletteError, match=r"^spp=0: samples per pixel must be at least 1"):
        scene.render(spp=0)
    with pytest.raises(roulette.RouletteError, match=r"termination"):
        scene.render(termination="rr:sometimes")
    with pytest.raises(roulette.RouletteError, match=r"time=0: must be a positive number of seconds"):
        scene.render(time=0)
    with pytest.raises(roulette.RouletteError, match=r"aovs: 'shadows'"):
        scene.render(aovs=["shadows"])
    with pytest.raises(roulette.RouletteError, match=r"on_interrupt"):
        scene.render(on_interrupt="ignore")
    with pytest.raises(roulette.RouletteError, match=r"not a valid parameter name"):
        roulette.load("builtin:cornell-box", defines={"a b": 1})
    with pytest.raises(roulette.RouletteError, match=r"unused parameter rho=0.5: the scene has no \$rho"):
        roulette.load("builtin:cornell-box", defines={"rho": 0.5, "res": 8})
    assert issubclass(roulette.RouletteError, ValueError)


def test_rendering_releases_the_gil():
    scene = roulette.load("builtin:cornell-box", defines={"res": 64})
    ticks = [0]
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks[0] += 1
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    t0 = time.perf_counter()
    scene.render(spp=64, threads=1)
    elapsed = time.perf_counter() - t0
    stop.set()
    t.join()
    # The other thread ran throughout the render: at least a tick per 10 ms (it asks for one
    # per millisecond), which a held GIL would not allow.
    assert ticks[0] > elapsed / 0.01, (ticks[0], elapsed)


def interrupt_after(seconds):
    timer = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    return timer


@pytest.fixture
def sigint_raises():
    # A process started in the background by a shell without job control inherits SIGINT
    # ignored, and Python then leaves it ignored: the SIGINT below would be lost and the
    # render run its 100000 spp. These tests are about what a KeyboardInterrupt does, so
    # they install Python's own handler for their duration.
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


@pytest.mark.usefixtures("sigint_raises")
def test_ctrl_c_stops_the_render_and_raises():
    scene = roulette.load("builtin:cornell-box", defines={"res": 128})
    t0 = time.perf_counter()
    interrupt_after(0.5)
    with pytest.raises(KeyboardInterrupt):
        scene.render(spp=100000)
    # 100000 spp would take an hour; stopping within a pixel takes a few passes' tiles.
    assert time.perf_counter() - t0 < 10


@pytest.mark.usefixtures("sigint_raises")
def test_ctrl_c_can_return_the_samples_so_far():
    scene = roulette.load("builtin:cornell-box", defines={"res": 64})
    interrupt_after(0.5)
    img, chans, stats = scene.render(spp=100000, aovs="sample_count", stats=True, on_interrupt="return")
    assert stats["interrupted"] is True
    counts = chans["sample_count"]
    assert counts.min() >= 1 and counts.max() < 100000
    assert np.isfinite(img).all() and img.mean() > 0


def test_progress_callback_and_bar(capsys):
    scene = roulette.load("builtin:cornell-box", defines={"res": 32})
    calls = []
    scene.render(spp=8, progress=lambda done, total: calls.append((done, total)))
    assert calls and calls[-1] == (32 * 32 * 8, 32 * 32 * 8)
    assert all(a[0] <= b[0] for a, b in zip(calls, calls[1:]))
    scene.render(spp=4, progress=True)
    # tqdm's bar or, without tqdm, a line per 10%: either way the end is on stderr.
    assert "100%" in capsys.readouterr().err

    def boom(done, total):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        scene.render(spp=10000, progress=boom)


def test_diff_is_the_command_lines(cli, tmp_path):
    for name, seed in [("a.exr", 1), ("b.exr", 2)]:
        run_cli(cli, ["render", "-D", "res=16", "--spp", "4", "--seed", str(seed), "-o", name, "--quiet"], tmp_path)
    p = run_cli(cli, ["diff", "a.exr", "b.exr", "--json"], tmp_path)
    want = json.loads(p.stdout)
    a = roulette.rgb(roulette.read_exr(tmp_path / "a.exr"))
    b = roulette.rgb(roulette.read_exr(tmp_path / "b.exr"))
    got = roulette.diff(a, b)
    assert got == want
    assert roulette.diff(a, a)["mse"] == [0.0, 0.0, 0.0]
    with pytest.raises(roulette.RouletteError):
        roulette.diff(a, b[:8])


def test_study_returns_its_metrics(tmp_path):
    out = tmp_path / "study"
    result = roulette.study("builtin:cornell-box", ["rr:albedo", "rr:mitsuba"], spp=4, runs=2,
                            defines={"res": 16}, reference_spp=32, out=out)
    with open(out / "metrics.json") as f:
        assert result == json.load(f)
    names = [s["name"] for s in result["strategies"]]
    assert names == ["rr:albedo", "rr:mitsuba"]
    assert all(math.isfinite(s["metrics"]["rel_mse"]) for s in result["strategies"])
    assert (out / "index.html").is_file()
    with pytest.raises(roulette.RouletteError, match="spp or time|give"):
        roulette.study("builtin:cornell-box", "rr:albedo", out=out)
