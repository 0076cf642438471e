#!/usr/bin/env bash
# How render time grows with triangle count, resolution and threads, for each backend:
#   bash bench/scaling.sh [ROULETTE] > scaling.txt
# Triangles: `roulette bench`'s bumpy sphere in the Cornell box at rings 16…1024
# (≈ 4·rings² triangles: 1k to 4M), 256², 16 spp. Resolution: the Cornell box at 64² to 512²,
# 16 spp. Threads: both scenes with 1 and 2 threads. Each line is `roulette bench`'s own
# (best of --repeat renders; load and build times, memory, samples/s).
set -euo pipefail
R=${1:-target/release/roulette}
backends="bvh"
# A real (tiny) render: `--help` would succeed before --accel is checked.
probe=$(mktemp -d)
if "$R" --accel embree render builtin:cornell-box -D res=2 --spp 1 --quiet -o "$probe/p.exr" >/dev/null 2>&1; then
    backends="bvh embree embree-fast"
fi
rm -rf "$probe"
echo "# $("$R" --version); $(nproc) cores; backends: $backends"
echo "## triangles (mesh scene, 256², 16 spp, best of 2)"
for rings in 16 50 160 512 1024; do
    for b in $backends; do
        echo -n "rings $rings $b: "
        "$R" --accel "$b" bench --rings "$rings" --repeat 2 | grep cornell-mesh
    done
done
echo "## resolution (Cornell box, 16 spp, best of 2)"
for res in 64 128 256 512; do
    for b in $backends; do
        echo -n "res $res $b: "
        "$R" --accel "$b" bench --rings 16 --res "$res" --repeat 2 | grep cornell-box
    done
done
echo "## threads (256², 16 spp, best of 2; the mesh at rings 512)"
for t in 1 2; do
    for b in $backends; do
        echo "threads $t $b:"
        "$R" --accel "$b" bench --threads "$t" --repeat 2 | grep tris
    done
done
