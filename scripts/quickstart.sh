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
first_val="$(ls "$data"/val/*.occseq | head -n 1)"
render="$data/render_$(basename "$first_val" .occseq).png"
"$occwm" render --sequence "$first_val" --frames 0,8,16 --frustum --out "$render"
echo "== render of $first_val written to $render"
