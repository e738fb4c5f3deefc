#!/usr/bin/env bash
# The benchmark's tracks and the baselines' tables on each (docs/results-mini.md "Tracks").
#   scripts/track-tables.sh [ROOT] [SEED] [SPLIT]
# Generates, where missing, ROOT/<SPLIT>-<track> for the tracks gt, view, mono, mono-drift and
# people (`occwm synth --track <SPLIT>-<track> --seed SEED`; the gt track is ROOT/<SPLIT>, as the
# quick start makes it), prints each track's observation quality (`occwm stats`), then every
# baseline (copy-last, pose-warp, history-vote, motion) on its val part: next and autoregressive,
# regions whole, view and unseen (and dynamic, with the person class's IoU, on people). Markdown
# on stdout, progress on stderr. Defaults: ROOT data, SEED 1, SPLIT mini.
set -euo pipefail
cd "$(dirname "$0")/.."
root="${1:-data}"
seed="${2:-1}"
split="${3:-mini}"
occwm="${OCCWM_CLI:-./build/tools/cli/occwm}"
py=python3  # the JSON is read with the standard library only
tracks=(gt view mono mono-drift people)

dir_of() {
  if [ "$1" = gt ]; then echo "$root/$split"; else echo "$root/$split-$1"; fi
}

for t in "${tracks[@]}"; do
  d="$(dir_of "$t")"
  if [ ! -f "$d/index.json" ]; then
    echo "track-tables: generating $d" >&2
    "$occwm" synth --track "$split-$t" --seed "$seed" --out "$d" --quiet
  fi
done

echo "## Observation quality ($split val, \`occwm stats DIR/val --json\`)"
echo
echo "| track | observation IoU / mIoU | in view | known % of voxels | drift per frame (m / deg) | drift over 16 frames |"
echo "|---|---:|---:|---:|---:|---:|"
for t in "${tracks[@]}"; do
  "$occwm" stats "$(dir_of "$t")/val" --json | "$py" scripts/track_rows.py stats "$t"
done
echo

for task in next autoregressive; do
  echo "## $task ($split val; IoU / mIoU in percent; \`occwm eval --baseline B --task $task --region R --data DIR\`)"
  echo
  echo "| track | region | copy-last | pose-warp | history-vote | motion |"
  echo "|---|---|---:|---:|---:|---:|"
  for t in "${tracks[@]}"; do
    regions=(whole view unseen)
    [ "$t" = people ] && regions+=(dynamic)
    for region in "${regions[@]}"; do
      echo "track-tables: $t $task $region" >&2
      "$occwm" eval --baseline copy-last --baseline pose-warp --baseline history-vote \
        --baseline motion --task "$task" --region "$region" --data "$(dir_of "$t")" --json |
        "$py" scripts/track_rows.py eval "$t" "$region"
    done
  done
  echo
done
