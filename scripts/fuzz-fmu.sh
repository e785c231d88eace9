#!/usr/bin/env bash
# Fuzz the FMU's C ABI: random call sequences against the exported library of three FMUs (the
# default flag with voltage ports and with current ports, the partly covered flag), each
# episode in a child process with a timeout. The test command runs about 1e5 calls; this
# script runs as many as asked.
#
#   scripts/fuzz-fmu.sh [--calls N] [--seed S] [--timeout SECONDS]
#
# A crash, a hang or a broken invariant fails with the seed, a shrunk reproducer (printed call
# by call) and the command that replays it.
set -euo pipefail
cd "$(dirname "$0")/.."

calls=1000000
seed=""
timeout=60
while [ $# -gt 0 ]; do
    case "$1" in
        --calls) calls="$2"; shift 2 ;;
        --seed) seed="$2"; shift 2 ;;
        --timeout) timeout="$2"; shift 2 ;;
        -h|--help) sed -n '2,11p' "$0"; exit 0 ;;
        *) echo "fuzz-fmu.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
done
case "$calls" in
    ''|*[!0-9]*) echo "fuzz-fmu.sh: --calls needs a positive integer, not \"$calls\"" >&2; exit 2 ;;
esac

export PIEZOFLAG_FUZZ_CALLS="$calls"
export PIEZOFLAG_FUZZ_TIMEOUT="$timeout"
if [ -n "$seed" ]; then
    export PIEZOFLAG_FUZZ_SEED="$seed"
fi
exec cargo test --release --test fmi_fuzz -- --nocapture fuzz_
