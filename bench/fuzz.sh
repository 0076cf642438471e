#!/bin/bash
# A longer run of the loaders' mutation fuzzer (tests/fuzz.rs): CASES inputs per reader
# (default 100000; 12 readers), fixed seeds. Prints what each reader accepted; failing inputs
# are kept in target/fuzz-failures/ (make each a regression test in tests/fuzz-regressions/).
#     bench/fuzz.sh [CASES]
set -euo pipefail
cd "$(dirname "$0")/.."
ROULETTE_FUZZ_CASES=${1:-100000} cargo test --release --test fuzz no_input_crashes -- --nocapture 2>&1 |
    grep -E '^fuzz |test result|failed|case'
