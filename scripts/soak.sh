#!/usr/bin/env bash
# The long-stream soak (issue 13 part 4): 10,000 observe + predict steps with a 6-step rollout
# every 50 on one session (the test Soak.* in tests/cpp/test_soak.cpp, which ctest runs with
# 1,000 steps). Prints the test's figures; docs/reliability.md records them.
#   scripts/soak.sh [steps]        (needs a release build: scripts/build.sh release)
set -euo pipefail
cd "$(dirname "$0")/.."
steps="${1:-10000}"
bin=build/tests/cpp/test_soak
[ -x "$bin" ] || { echo "soak: $bin not built (scripts/build.sh release)" >&2; exit 1; }
start=$(date +%s)
OCCWM_SOAK_STEPS="$steps" "$bin" --gtest_brief=1
echo "soak: $steps steps passed in $(( $(date +%s) - start )) s" >&2
