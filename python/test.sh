#!/usr/bin/env bash
# Builds the Python package from source into a virtual environment (target/python-venv) and
# runs its tests: `bash python/test.sh`. Needs python3 (≥ 3.9) with venv and pip, and the
# Rust toolchain; pip fetches maturin, numpy, pytest and matplotlib from PyPI.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/python-venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check "./python[test]" mypy
# The native module's stubs must match it, and the package must type-check against them.
"$venv/bin/python" -m mypy.stubtest roulette._roulette
"$venv/bin/python" -m mypy -p roulette
# The tests compare with the command line's binary (built here if missing).
[ -x target/release/roulette ] || cargo build --release --quiet
# From the root: `python -m pytest` in python/ would import the source folder, not the install.
ROULETTE_BIN="$PWD/target/release/roulette" "$venv/bin/pytest" -q python/tests "$@"
