#!/usr/bin/env bash
# The latency table of the README and docs/benchmarks.md, from one command: `occwm bench` on the
# shipped models (roboocc-small and the default roboocc-geo-small), every engine beside the
# runtime (PyTorch full window and streaming; ONNX Runtime full window and streaming when
# scripts/install-bench-extras.sh has installed it, else reported as skipped), same scene,
# threads 1 and 2. Markdown on stdout; JSON reports in out/bench/.
#   scripts/bench.sh [reps] [precision]   (reps default 20; precision fp32 (default) or bf16, the
#   runtime's operands, out/bench/<model>-bf16.json; needs a release build: scripts/build.sh release)
# Time it on an otherwise idle machine: the figures are wall-clock latencies.
set -euo pipefail
cd "$(dirname "$0")/.."
reps="${1:-20}"
precision="${2:-fp32}"
suffix=""
[ "$precision" = fp32 ] || suffix="-$precision"
cli=build/tools/cli/occwm
[ -x "$cli" ] || { echo "bench: $cli not built (scripts/build.sh release)" >&2; exit 1; }
mkdir -p out/bench
for model in roboocc-small roboocc-geo-small; do
  echo "## $model ($precision)"
  echo
  "$cli" bench --model "models/$model.occwm" --threads 1,2 --reps "$reps" --warmup 3 \
    --precision "$precision" --json-out "out/bench/$model$suffix.json"
  echo
done
