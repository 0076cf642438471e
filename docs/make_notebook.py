"""Writes docs/notebook.ipynb from the cells below (the notebook's source of truth is this
file; run `python3 docs/make_notebook.py` after editing, then `python3 docs/run_notebook.py
--write` to store its outputs)."""
import json
import pathlib

CELLS = [
    ("markdown", """# How paths end: a study of termination rules from Python

This notebook renders roulette's white room (a diffuse box of albedo 0.95: long paths) with
several termination rules, and measures what each costs and what it buys: bias, variance,
time and efficiency = 1/(relMSE × time). It runs in a few tens of seconds on 2 cores; raise
`RES` and the sample counts for smoother curves.

It needs `pip install ./python matplotlib` (see the README's "From Python"). CI runs it
(python/tests/test_notebook.py), so it cannot rot."""),
    ("code", """import time
import numpy as np
import matplotlib.pyplot as plt
import roulette

RES = 48
scene = roulette.load("builtin:white-room", defines={"res": RES})
print(scene, "termination in the file:", scene.termination)"""),
    ("markdown", """## A reference

Russian roulette is unbiased, so a long render with any unbiased rule is a reference. Its
own noise enters every relMSE below, so it gets many more samples than the renders judged
against it."""),
    ("code", """t0 = time.perf_counter()
reference, ref_stats = scene.render(spp=512, seed=1000, termination="rr:mitsuba", stats=True)
print(f"reference: {ref_stats['samples']} samples in {time.perf_counter() - t0:.1f} s, "
      f"mean path length {ref_stats['mean_path_length']:.2f}")"""),
    ("markdown", """## Rules at equal samples

Each rule renders 4 independent runs of 8 spp. The relMSE of a run against the reference
splits into bias² (the mean image's error, less the variance the mean of 4 runs still
holds: with 4 runs this estimate is itself noisy, and the reference's own noise adds to it)
and variance (the runs' spread). Times this short are noisy too: a study below does it
properly. `cutoff:3` stops every path after 3 bounces: it is fast and biased.
The roulette rules differ in when paths die, which shows in time and variance."""),
    ("code", """RULES = ["cutoff:3", "rr:constant:0.5", "rr:albedo", "rr:throughput", "rr:mitsuba"]
RUNS, SPP = 4, 8
rows = []
for rule in RULES:
    imgs, secs, lengths = [], 0.0, None
    for k in range(RUNS):
        img, st = scene.render(spp=SPP, seed=k, termination=rule, stats=True)
        imgs.append(img)
        secs += st["seconds"]
        lengths = st["path_length_histogram"]
    imgs = np.stack(imgs)
    rel = lambda e: float(np.mean(e / (reference ** 2 + 1e-2)))
    rel_mse = np.mean([rel((im - reference) ** 2) for im in imgs])
    variance = rel(imgs.var(axis=0, ddof=1))
    # The mean of RUNS images still holds variance/RUNS: what is left is bias².
    bias2 = rel((imgs.mean(0) - reference) ** 2) - variance / RUNS
    seconds = secs / RUNS
    rows.append(dict(rule=rule, rel_mse=rel_mse, bias2=bias2, variance=variance, seconds=seconds,
                     efficiency=1.0 / (rel_mse * seconds), lengths=lengths, image=imgs[0]))
print(f"{'rule':<18}{'relMSE':>10}{'bias²':>10}{'variance':>10}{'seconds':>9}{'efficiency':>12}")
for r in rows:
    print(f"{r['rule']:<18}{r['rel_mse']:>10.4f}{r['bias2']:>10.4f}{r['variance']:>10.4f}"
          f"{r['seconds']:>9.3f}{r['efficiency']:>12.1f}")"""),
    ("code", """fig, axes = plt.subplots(1, len(rows) + 1, figsize=(2.2 * (len(rows) + 1), 2.6))
tone = lambda x: np.clip(x / (1 + x), 0, 1) ** (1 / 2.2)
for ax, r in zip(axes, rows):
    ax.imshow(tone(r["image"]))
    ax.set_title(r["rule"], fontsize=8)
    ax.axis("off")
axes[-1].imshow(tone(reference))
axes[-1].set_title("reference", fontsize=8)
axes[-1].axis("off")
fig.tight_layout()"""),
    ("code", """fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.2))
for r in rows:
    h = np.array(r["lengths"], dtype=float)
    a.semilogy(np.arange(len(h)), h / h.sum(), label=r["rule"])
a.set_xlabel("scattering events")
a.set_ylabel("share of paths")
a.legend(fontsize=7)
a.set_title("How long paths live")
b.bar([r["rule"] for r in rows], [r["efficiency"] for r in rows])
b.set_ylabel("1 / (relMSE × seconds)")
b.set_title("Efficiency at equal samples")
b.tick_params(axis="x", labelsize=7, rotation=20)
fig.tight_layout()"""),
    ("markdown", """## The same as a study

At equal samples `cutoff:3` can look efficient: it is fast, and at 8 spp the others' variance
is still large, while its error is all bias, which no number of samples removes. At equal
time, with enough samples for variance to fall, it loses (the study below).

`roulette.study` is `roulette study`: equal time (or samples), several runs per strategy,
bias separated from variance with standard errors, and a report (`index.html`) next to
`metrics.json`, whose content it returns."""),
    ("code", """result = roulette.study("builtin:white-room", ["cutoff:3", "rr:albedo", "rr:mitsuba"],
                        time=0.5, runs=3, defines={"res": RES}, reference_spp=256,
                        out="study-white-room")
for s in result["strategies"]:
    m = s["metrics"]
    print(f"{s['name']:<12} spp {s['spp']:>6.0f}  relMSE {m['rel_mse']:.4f}  "
          f"bias² {m['rel_bias2']:.1e} ± {m['rel_bias2_se']:.1e}  "
          f"efficiency {s['efficiency']:.1f} ({s['relative_efficiency']:.2f}× the best)")"""),
]


def main():
    cells = []
    for kind, text in CELLS:
        lines = text.splitlines(keepends=True)
        cell = {"cell_type": kind, "metadata": {}, "source": lines}
        if kind == "code":
            cell.update(execution_count=None, outputs=[])
        cells.append(cell)
    nb = {"cells": cells, "metadata": {"kernelspec": {"display_name": "Python 3", "language": "python",
                                                      "name": "python3"},
                                       "language_info": {"name": "python"}},
          "nbformat": 4, "nbformat_minor": 5}
    path = pathlib.Path(__file__).with_name("notebook.ipynb")
    path.write_text(json.dumps(nb, indent=1) + "\n")
    print("wrote", path)


if __name__ == "__main__":
    main()
