#!/usr/bin/env bash
# The README's main-job command: installs everything, builds, generates the mini synthetic
# benchmark, forecasts mini val with the shipped default model (next-state and autoregressive)
# beside the geometric baselines, writes renders of forecast vs ground truth, and measures the
# latency against the PyTorch reference on the same weights.
# DATA (default data/mini) is reused when it already holds a complete benchmark; OUT (default
# out/quickstart) receives the forecasts and pictures.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/build.sh release
occwm=./build/tools/cli/occwm
data="${DATA:-data/mini}"
out="${OUT:-out/quickstart}"
model="${MODEL:-models/roboocc-small.occwm}"

if [ ! -f "$data/index.json" ]; then
  echo "== generating the mini benchmark in $data"
  "$occwm" synth --split mini --seed 1 --out "$data"
fi
echo "== statistics (synthetic mini vs real Occ-ScanNet)"
"$occwm" stats "$data"
echo "== the default model"
"$occwm" inspect "$model" | head -n 12
for task in next autoregressive; do
  echo "== $task on mini val: the model (C++ runtime) beside copy-last and pose-warp"
  "$occwm" eval --model "$model" --baseline copy-last --baseline pose-warp --task "$task" \
    --data "$data"
done
first_val="$(ls "$data"/val/*.occseq | head -n 1)"
for task in next autoregressive; do
  echo "== forecasting $first_val ($task)"
  "$occwm" predict --model "$model" --sequence "$first_val" --task "$task" --out "$out"
done
echo "== latency: runtime vs the PyTorch reference on the same weights (1 thread)"
"$occwm" bench --model "$model" --sequence "$first_val" --threads 1 --reps 10 --warmup 2
echo "== renders of forecast vs ground truth in $out/"
