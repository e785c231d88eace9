#!/usr/bin/env bash
# The main job: export the embedded default model as an FMI 2.0 CS FMU and run it in fmpy.
# Usage: bash scripts/run-default-fmu.sh [--u 22] [--stop 10] [--step 1e-3] [--cubic [--inertia off|consistent|printed]]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
mkdir -p target/fmu
./target/release/piezoflag export -o target/fmu/fully_covered.fmu
py="$(bash tests/python/setup_venv.sh | tail -n 1)"
"$py" scripts/run_fmu.py target/fmu/fully_covered.fmu "$@"
