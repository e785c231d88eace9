#!/usr/bin/env bash
# Install ngspice's shared library (Debian package libngspice0) when it is missing. Idempotent:
# does nothing (no network) when libngspice.so.0 is already known to the dynamic linker.
# Needs root (CI runs as root) or passwordless sudo for the apt step.
set -euo pipefail
if ldconfig -p 2>/dev/null | grep 'libngspice\.so\.0 ' >/dev/null; then
  echo "libngspice0: present"
  exit 0
fi
sudo=""
if [[ "$(id -u)" != 0 ]]; then
  if command -v sudo >/dev/null 2>&1; then sudo="sudo -n"; else
    echo "setup_ngspice.sh: libngspice.so.0 is missing and we are not root: run 'apt-get install -y libngspice0' as root" >&2
    exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq libngspice0 >/dev/null
ldconfig -p | grep 'libngspice\.so\.0 ' >/dev/null || { echo "setup_ngspice.sh: libngspice0 installed but libngspice.so.0 not found" >&2; exit 1; }
echo "libngspice0: installed"
