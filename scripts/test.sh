#!/usr/bin/env bash
# The project's whole test suite (the README's test command; CI runs exactly this).
# Idempotent: safe to run again on the same machine.
set -euo pipefail
cd "$(dirname "$0")/.."
# each section header carries the seconds elapsed so far (where the time goes)
section() { echo "== [${SECONDS} s] $*"; }

section "formatting and lints"
cargo fmt --all -- --check
cargo clippy --release --all-targets -- -D warnings
section "API docs (warnings are errors)"
# --release: the dependencies as the release clippy run above checked them (the dev profile would
# check them all again)
RUSTDOCFLAGS="-D warnings" cargo doc --release --no-deps --lib --quiet

section "portable FMU library (glibc 2.17 via cargo-zigbuild + zig, pinned venv; the FMUs exported below hold it)"
bash scripts/build-portable.sh

section "Rust tests (release)"
cargo test --release

section "FMU checks in real hosts (fmpy validate/simulate, fmutool, libcosimpy; pinned venv)"
bash tests/python/run_checks.sh

section "ngspice co-simulation (installs libngspice0 via apt when missing; ngspice vs Python bridge)"
bash tests/python/run_ngspice.sh

section "design studies on Dask (2-worker LocalCluster: grid vs serial runs, killed worker, resume; pinned venv)"
bash tests/python/run_design.sh

section "all tests passed"
