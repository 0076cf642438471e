"""The equal-time table of BENCHMARKS.md ("Learned termination at equal time") from the
studies bench/learned_study.sh wrote: per scene, each strategy's efficiency relative to the
best classic rule of that scene (± from the efficiencies' standard errors), the same by the
strategies' own error (the study's `own_efficiency`: the reference's noise taken out), and
their spp and rays per sample; then the same own-error efficiency with rays as the cost (what
EARS's cost model counts) and each strategy's rays per second, both relative to the best
classic rule by own error. Usage: python3 bench/learned_table.py [target/learned-studies]"""
import json
import os
import sys

root = sys.argv[1] if len(sys.argv) > 1 else "target/learned-studies"
order = ["white-room", "dark-room", "glass", "veach-ajar", "living-room", "staircase"]
studies = [(n, json.load(open(os.path.join(root, n, "metrics.json")))) for n in order
           if os.path.exists(os.path.join(root, n, "metrics.json"))]
names = [s["name"] for s in studies[0][1]["strategies"]]
print("| scene | best classic | " + " | ".join(f"`{n}`" for n in names) + " |")
print("|---|---|" + "---|" * len(names))
for scene, d in studies:
    classic = [s for s in d["strategies"] if not s.get("learned")]
    best = max(classic, key=lambda s: s["efficiency"])
    cells = []
    for s in d["strategies"]:
        r = s["efficiency"] / best["efficiency"]
        se = r * ((s["efficiency_se"] / s["efficiency"]) ** 2 + (best["efficiency_se"] / best["efficiency"]) ** 2) ** 0.5
        cells.append(f"{r:.2f} ± {se:.2f}")
    print(f"| {scene} ({d['width']}×{d['height']}) | `{best['name']}` | " + " | ".join(cells) + " |")
print()
print("By the strategies' own error (variance + bias², without the reference's noise):")
print()


def own_error_table(cell):
    """A table of every strategy against the best classic rule by own error: cell(s, best)."""
    print("| scene | best classic | " + " | ".join(f"`{n}`" for n in names) + " |")
    print("|---|---|" + "---|" * len(names))
    for scene, d in studies:
        classic = [s for s in d["strategies"] if not s.get("learned")]
        best = max(classic, key=lambda s: s["own_efficiency"])
        print(f"| {scene} | `{best['name']}` | " + " | ".join(cell(s, best) for s in d["strategies"]) + " |")


own_error_table(lambda s, best: f"{s['own_efficiency'] / best['own_efficiency']:.2f}")
print()
print("spp per run and rays per sample:")
print()
print("| scene | " + " | ".join(f"`{n}`" for n in names) + " |")
print("|---|" + "---|" * len(names))
for scene, d in studies:
    print(f"| {scene} | " + " | ".join(f"{s['spp']:.0f}, {s['rays_per_sample']:.1f}" for s in d["strategies"]) + " |")
print()
print("By own error with rays as the cost (error × rays traced, the cost EARS's model counts), then")
print("rays per second, both relative to the best classic rule by own error:")
print()


def per_ray(s):
    return s["own_efficiency"] / s["rays_per_second"]


own_error_table(lambda s, best: f"{per_ray(s) / per_ray(best):.2f}; {s['rays_per_second'] / best['rays_per_second']:.2f}")
