#!/usr/bin/env bash
# Installs the optional engines `occwm bench` compares against, beside PyTorch (which
# scripts/install-deps.sh installs): Debian's python3-onnx (the exporter's checker) and ONNX
# Runtime 1.30.0 for Node.js from the npm registry, into benchmarks/onnxruntime/node_modules.
# Not part of the build or the tests: without these, `occwm bench` reports ONNX Runtime as skipped.
# onnxruntime-node's install script would download GPU binaries; ONNXRUNTIME_NODE_INSTALL=skip
# keeps the CPU library the package ships (offline after the package itself).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
missing=()
for p in python3-onnx nodejs npm; do
  if [ "$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)" != "install ok installed" ]; then
    # node and npm may come from elsewhere than Debian's packages: only install what is absent.
    if [ "$p" = nodejs ] && command -v node >/dev/null; then continue; fi
    if [ "$p" = npm ] && command -v npm >/dev/null; then continue; fi
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "install-bench-extras: installing ${missing[*]}"
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

cd benchmarks/onnxruntime
ONNXRUNTIME_NODE_INSTALL=skip npm install --no-audit --no-fund --loglevel=error
node -e "require('onnxruntime-node'); console.log('install-bench-extras: onnxruntime-node', require('onnxruntime-node/package.json').version)"
