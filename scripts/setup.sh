#!/usr/bin/env bash
# Creates .venv and installs the project with all extras. Installs the Debian packages that headless
# EGL rendering needs when they are missing. torch==2.13.0 (a CPU build on this machine's disk) is
# installed first so that pip never pulls a multi-GB CUDA build. The rest is installed at the versions
# in scripts/constraints.txt, the ones the README's figures were measured with.
set -euo pipefail
cd "$(dirname "$0")/.."
need=()
for pkg in libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libglx-mesa0; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ]; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}"
  else
    sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}"
  fi
fi
PYTHON=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q torch==2.13.0
.venv/bin/python -m pip install -q -c scripts/constraints.txt -e ".[rl,dev]"
