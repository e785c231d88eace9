#!/usr/bin/env bash
# The main job: export the embedded default model as an FMI 2.0 CS FMU (or, with --fmi 3, an
# FMI 3.0 CS FMU) and run it in fmpy.
# Usage: bash scripts/run-default-fmu.sh [--fmi 2|3] [--u 22] [--stop 10] [--step 1e-3] [--cubic [--inertia off|consistent|printed]]
set -euo pipefail
cd "$(dirname "$0")/.."
fmi=2
args=()
while [ $# -gt 0 ]; do
    case "$1" in
        --fmi) fmi="${2:-}"; shift 2 || { echo "run-default-fmu.sh: --fmi needs 2 or 3" >&2; exit 2; } ;;
        *) args+=("$1"); shift ;;
    esac
done
case "$fmi" in
    2) fmu=target/fmu/fully_covered.fmu ;;
    3) fmu=target/fmu/fully_covered_fmi3.fmu ;;
    *) echo "run-default-fmu.sh: --fmi $fmi: expected 2 or 3" >&2; exit 2 ;;
esac
cargo build --release --quiet
mkdir -p target/fmu
./target/release/piezoflag export --fmi "$fmi" -o "$fmu"
py="$(bash tests/python/setup_venv.sh | tail -n 1)"
"$py" scripts/run_fmu.py "$fmu" ${args[@]+"${args[@]}"}
