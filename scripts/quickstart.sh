#!/usr/bin/env bash
# The README's main-job command: installs everything, builds, generates the mini synthetic
# benchmark and prints its statistics and the geometric baselines' scores on mini val.
# DATA (default data/mini) is reused when it already holds a complete benchmark.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/build.sh release
occwm=./build/tools/cli/occwm
data="${DATA:-data/mini}"

if [ ! -f "$data/index.json" ]; then
  echo "== generating the mini benchmark in $data"
  "$occwm" synth --split mini --seed 1 --out "$data"
fi
echo "== statistics (synthetic mini vs real Occ-ScanNet)"
"$occwm" stats "$data"
for task in next autoregressive; do
  for baseline in copy-last pose-warp; do
    echo "== $baseline, $task, mini val"
    "$occwm" eval --baseline "$baseline" --task "$task" --data "$data"
  done
done
"$occwm" render --sequence "$data/val/scene_0000.occseq" --frames 0,8,16 --frustum --out "$data/render_val_scene_0000.png"
echo "== render written to $data/render_val_scene_0000.png"
