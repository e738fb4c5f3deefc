#!/usr/bin/env bash
# Runs every libFuzzer target for a bounded time, corpus seeded with real files made by the
# release build (scripts/build.sh release and scripts/build.sh fuzz first).
# Usage: scripts/fuzz.sh [seconds-per-target]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# Seeds: a few short synthetic sequences written by the real writer.
./build/tools/cli/occwm synth --split tiny --seed 7 --frames 2 --out "$work/synth" --quiet
mkdir -p "$work/corpus_sequence"
cp "$work"/synth/*/*.occseq "$work/corpus_sequence/"

status=0
for target in sequence; do
  bin="build-fuzz/tests/fuzz/fuzz_${target}"
  echo "fuzz_${target}: ${seconds} s"
  if ! "$bin" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
      "$work/corpus_${target}" >"$work/fuzz_${target}.log" 2>&1; then
    tail -50 "$work/fuzz_${target}.log"
    status=1
  else
    grep -E "stat::number_of_executed_units|Done" "$work/fuzz_${target}.log" | tail -2
  fi
done
exit $status
