#!/usr/bin/env bash
# The README's main-job command: installs everything, builds, generates the mini synthetic
# benchmark, forecasts mini val with the shipped default model (next-state and autoregressive)
# beside the geometric baselines (history-vote: the best of them) twice: with ground-truth
# history frames, and with each frame's own camera view (the `view` track: what a robot's depth
# perception gives), writes renders of forecast vs ground truth, and measures the latency
# against the PyTorch reference on the same weights.
#
# Environment (all optional):
#   DATA   benchmark directory (default data/mini), reused when it already holds a complete one
#   SPLIT  the synth split generated into DATA when it is missing (default mini)
#   VIEW_DATA  the view track's directory (default DATA-view, e.g. data/mini-view); its val
#          part (track SPLIT-view, --only val) is generated when it is missing
#   OUT    receives the forecasts and pictures (default out/quickstart)
#   MODEL  the model file (default: the shipped default model, models/roboocc-aligned-small.occwm)
#   BENCH_REPS  repetitions of the latency measurement (default 10)
#   OCCWM_BIN   an already built `occwm`: skips the install and build steps (the quick-start
#               test, tests/cli/quickstart.cmake, runs the script this way on the tiny split)
#
# Under `set -o pipefail` a pipeline fails when an early reader (head, grep -q) closes the pipe
# while the writer is still writing (SIGPIPE, exit 141): this script uses no pipelines; keep it
# that way (tests/cli/scripts_lint.cmake checks every script in scripts/).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -n "${OCCWM_BIN:-}" ]; then
  occwm="$OCCWM_BIN"
else
  ./scripts/install-deps.sh
  # Only the CLI: the tests, benchmarks and the Python binding come with scripts/test.sh.
  ./scripts/build.sh release occwm
  occwm=./build/tools/cli/occwm
fi
data="${DATA:-data/mini}"
split="${SPLIT:-mini}"
out="${OUT:-out/quickstart}"
view_data="${VIEW_DATA:-$data-view}"
model="${MODEL:-models/roboocc-aligned-small.occwm}"
reps="${BENCH_REPS:-10}"

if [ ! -f "$data/index.json" ]; then
  echo "== generating the $split benchmark in $data"
  "$occwm" synth --split "$split" --seed 1 --out "$data"
fi
echo "== statistics (synthetic $split vs real Occ-ScanNet)"
"$occwm" stats "$data"
echo "== the default model"
"$occwm" inspect --summary "$model"
for task in next autoregressive; do
  echo "== $task on $split val: the model (C++ runtime) beside copy-last, pose-warp and history-vote"
  "$occwm" eval --model "$model" --baseline copy-last --baseline pose-warp \
    --baseline history-vote --task "$task" --data "$data"
done
if [ ! -f "$view_data/index.json" ]; then
  echo "== generating the $split-view track's val part in $view_data"
  "$occwm" synth --track "$split-view" --seed 1 --only val --out "$view_data"
fi
for task in next autoregressive; do
  echo "== $task on the $split-view track (each history frame its own camera view): the model beside pose-warp and history-vote"
  "$occwm" eval --model "$model" --baseline pose-warp --baseline history-vote --task "$task" \
    --data "$view_data"
done
val_files=("$data"/val/*.occseq)
if [ ! -f "${val_files[0]}" ]; then
  echo "quickstart: no .occseq files in $data/val" >&2
  exit 1
fi
first_val="${val_files[0]}"
for task in next autoregressive; do
  echo "== forecasting $first_val ($task)"
  "$occwm" predict --model "$model" --sequence "$first_val" --task "$task" --out "$out"
done
echo "== latency: runtime vs the PyTorch reference on the same weights (1 thread)"
"$occwm" bench --model "$model" --sequence "$first_val" --threads 1 --reps "$reps" --warmup 2
echo "== renders of forecast vs ground truth in $out/"
echo "== quick start done"
