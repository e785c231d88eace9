#!/usr/bin/env bash
# Fuzz the FMU's C ABI: random call sequences against the exported library, each episode in a
# child process with a timeout. FMI 2 (tests/fmi_fuzz.rs): the 34 fmi2* functions of three
# FMUs (the default flag with voltage ports and with current ports, the partly covered flag);
# FMI 3 (tests/fmi3_fuzz.rs): the 75 fmi3* functions of the same three models as FMI 3
# packages. The test commands run about 1e5 calls each; this script runs as many as asked.
#
#   scripts/fuzz-fmu.sh [--fmi 2|3|all] [--calls N] [--seed S] [--timeout SECONDS]
#
#   --fmi      which ABI to fuzz (default all: FMI 2, then FMI 3)
#   --calls    calls per ABI, shared by its three FMUs (default 1000000)
#   --seed     base seed, an unsigned integer (default: the test's fixed seed)
#   --timeout  seconds an episode may run before it counts as a hang (default 60)
#
# A crash, a hang or a broken invariant fails with the seed, a shrunk reproducer (printed call
# by call) and the command that replays it.
set -euo pipefail
cd "$(dirname "$0")/.."

calls=1000000
seed=""
timeout=60
fmi=all
while [ $# -gt 0 ]; do
    case "$1" in
        --calls) calls="$2"; shift 2 ;;
        --seed) seed="$2"; shift 2 ;;
        --timeout) timeout="$2"; shift 2 ;;
        --fmi) fmi="$2"; shift 2 ;;
        -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
        *) echo "fuzz-fmu.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
done
case "$calls" in
    ''|*[!0-9]*) echo "fuzz-fmu.sh: --calls needs a positive integer, not \"$calls\"" >&2; exit 2 ;;
esac
case "$timeout" in
    ''|*[!0-9]*) echo "fuzz-fmu.sh: --timeout needs a positive integer (seconds), not \"$timeout\"" >&2; exit 2 ;;
esac
case "$fmi" in
    2) tests=(fmi_fuzz) ;;
    3) tests=(fmi3_fuzz) ;;
    all) tests=(fmi_fuzz fmi3_fuzz) ;;
    *) echo "fuzz-fmu.sh: --fmi needs 2, 3 or all, not \"$fmi\"" >&2; exit 2 ;;
esac

export PIEZOFLAG_FUZZ_CALLS="$calls"
export PIEZOFLAG_FUZZ_TIMEOUT="$timeout"
if [ -n "$seed" ]; then
    export PIEZOFLAG_FUZZ_SEED="$seed"
fi
for t in "${tests[@]}"; do
    echo "== $t: $calls calls"
    start=$(date +%s)
    cargo test --release --test "$t" -- --nocapture fuzz_
    echo "== $t: wall time $(( $(date +%s) - start )) s"
done
