#!/usr/bin/env bash
# A short, reproducible fuzzing pass over every target (fixed seed and run counts), for CI
# and local checks; needs a nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`).
# Longer local runs: cargo +nightly fuzz run --fuzz-dir rust/fuzz config -O -- -max_total_time=600
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo +nightly fuzz run --fuzz-dir rust/fuzz config -O -- -seed=1 -runs="${FUZZ_CONFIG_RUNS:-20000}"
cargo +nightly fuzz run --fuzz-dir rust/fuzz step -O -- -seed=1 -runs="${FUZZ_STEP_RUNS:-5000}"
cargo +nightly fuzz run --fuzz-dir rust/fuzz snapshot -O -- -seed=1 -runs="${FUZZ_SNAPSHOT_RUNS:-5000}"
