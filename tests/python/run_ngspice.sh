#!/usr/bin/env bash
# The ngspice co-simulation checks: install libngspice0 if missing (apt, idempotent), the pinned
# venv (idempotent), then run tests/python/test_ngspice.py (about a minute).
# Usage (from anywhere): bash tests/python/run_ngspice.sh
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
bash "$here/setup_ngspice.sh"
py="$(bash "$here/setup_venv.sh" | tail -n 1)"
out="$repo/target/ngspice-test"
mkdir -p "$out"
# the CLI as the Rust tests build it (`cargo test` resolves the dev-dependencies too, so its build
# of the library and binary differs from `cargo build`'s: building it that way here reuses the
# test suite's instead of compiling both again)
(cd "$repo" && cargo test --release --quiet --test cli --no-run)
PIEZOFLAG_BIN="$repo/target/release/piezoflag" "$py" "$here/test_ngspice.py" "$out"
