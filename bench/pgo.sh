#!/usr/bin/env bash
# A profile-guided build (README, "Render"; BENCHMARKS.md): builds roulette instrumented,
# renders a training set of scenes with it (the built-in rooms, the Cornell box, a mesh, a
# textured interior, a learned render: every integrator loop, BSDF and policy that users run
# hot), merges the profile and builds the `fast` profile (fat LTO, one codegen unit) with it
# and `-C target-cpu=native`. Images are the same to the bit as `--release`'s (PGO changes
# code layout and inlining, never a floating-point operation).
# Needs llvm-profdata of rustc's LLVM: `rustup component add llvm-tools`.
# Usage: bench/pgo.sh   → target/HOST/fast/roulette, HOST as `rustc -vV` names it (about 8 minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
host=$(rustc -vV | awk '/^host:/ {print $2}')
sysroot=$(rustc --print sysroot)
profdata="$sysroot/lib/rustlib/$host/bin/llvm-profdata"
if [ ! -x "$profdata" ]; then
    echo "bench/pgo.sh: $profdata is missing; run: rustup component add llvm-tools" >&2
    exit 1
fi
data=$(pwd)/target/pgo-data
rm -rf "$data"
mkdir -p "$data"
# --target keeps RUSTFLAGS off the build script, and puts each build in target/$host/…
RUSTFLAGS="-C target-cpu=native -C profile-generate=$data" \
    cargo build --profile fast --target "$host" --target-dir target/pgo-gen --quiet
gen=target/pgo-gen/$host/fast/roulette
out=$(mktemp -d)
train() { "$gen" render "$@" --quiet -o "$out/x.exr" >/dev/null; }
train builtin:cornell-box -D res=128 --spp 32
train builtin:white-room -D res=96 --spp 8
train builtin:dark-room -D res=128 --spp 32
train builtin:glass -D res=96 --spp 16
train builtin:cornell-box -D res=96 --spp 16 --accel bvh
train builtin:white-room -D res=64 --spp 64 --termination ears
train builtin:glass -D res=64 --spp 16 --dielectric split
# Two shrunk interiors (textures, principled, volpath), where ../shared/scenes/real has them.
# shellcheck source=bench/learned_lib.sh
. bench/learned_lib.sh
if [ -d ../shared/scenes/real/bitterli-veach-ajar ]; then
    train "$(prep bitterli-veach-ajar/scene.xml 160)" -D integrator=path --spp 16
fi
if [ -d ../shared/scenes/real/bitterli-staircase2 ]; then
    train "$(prep bitterli-staircase2/scene.xml 96)" -D integrator=volpath --spp 16
fi
rm -rf "$out"
"$profdata" merge -o "$data/merged.profdata" "$data"
RUSTFLAGS="-C target-cpu=native -C profile-use=$data/merged.profdata -C llvm-args=-pgo-warn-missing-function=false" \
    cargo build --profile fast --target "$host" --quiet
echo "target/$host/fast/roulette"
