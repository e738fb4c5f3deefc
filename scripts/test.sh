#!/usr/bin/env bash
# The README's test command: installs everything, builds, runs every test.
#   1. release build: the whole ctest suite (GoogleTest, CLI checks, pytest registered in ctest)
#   2. ASan + UBSan build: the C++ and CLI tests again under the sanitizers
#   3. fuzz build (clang/libFuzzer): each fuzz target (the file parsers, the session, the snapshot) for a bounded time
# OCCWM_FUZZ_SECONDS (default 30) bounds each fuzz target; OCCWM_SKIP_SANITIZERS=1 skips 2 and 3.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh

jobs="$(nproc)"
echo "== release build and full test suite"
./scripts/build.sh release
ctest --preset release -j "$jobs"

if [ "${OCCWM_SKIP_SANITIZERS:-0}" != "1" ]; then
  echo "== ASan/UBSan build and C++/CLI tests"
  ./scripts/build.sh asan
  ctest --preset asan -j "$jobs"

  echo "== fuzzing each file parser for ${OCCWM_FUZZ_SECONDS:-30} s"
  ./scripts/build.sh fuzz fuzz_sequence fuzz_model fuzz_session fuzz_snapshot
  ./scripts/fuzz.sh "${OCCWM_FUZZ_SECONDS:-30}"
fi
echo "== all tests passed"
