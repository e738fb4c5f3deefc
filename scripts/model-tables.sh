#!/usr/bin/env bash
# A model's tables on every track of the benchmark (docs/results-mini.md): the model (the C++
# runtime), its ablation (SessionParams::world_model = false) and the baselines pose-warp,
# history-vote and motion, next and autoregressive, regions whole and unseen (and dynamic, with
# the person class's IoU, on people), and the model minus the best baseline.
#   scripts/model-tables.sh MODEL [ROOT] [SPLIT] [SEED]
# The tracks are ROOT/<SPLIT> (gt) and ROOT/<SPLIT>-<track>, generated where missing with
# `occwm synth --track <SPLIT>-<track> --seed SEED --only val`. Defaults: ROOT data, SPLIT mini,
# SEED 1. Markdown on stdout, progress on stderr. THREADS (default 2): scenes in parallel.
set -euo pipefail
cd "$(dirname "$0")/.."
model="$1"
root="${2:-data}"
split="${3:-mini}"
seed="${4:-1}"
occwm="${OCCWM_CLI:-./build/tools/cli/occwm}"
threads="${THREADS:-2}"
py=python3  # the JSON is read with the standard library only
tracks=(gt view mono mono-drift people)

dir_of() {
  if [ "$1" = gt ]; then echo "$root/$split"; else echo "$root/$split-$1"; fi
}

for t in "${tracks[@]}"; do
  d="$(dir_of "$t")"
  if [ ! -d "$d/val" ]; then
    echo "model-tables: generating $d (val)" >&2
    if [ "$t" = gt ]; then track="$split"; else track="$split-$t"; fi
    if [ "$t" = gt ]; then
      "$occwm" synth --split "$split" --seed "$seed" --only val --out "$d" --quiet
    else
      "$occwm" synth --track "$track" --seed "$seed" --only val --out "$d" --quiet
    fi
  fi
done

for task in next autoregressive; do
  echo "## $task ($split val, seed $seed; IoU / mIoU in percent; \`occwm eval --model $(basename "$model") --ablation --baseline B --task $task --region R\`)"
  echo
  if [ "$task" = next ]; then
    echo "| track | region | model | ablation | pose-warp | history-vote | motion | model - best baseline |"
    echo "|---|---|---:|---:|---:|---:|---:|---:|"
  else
    echo "| track | region | model | ablation | pose-warp | history-vote | motion | model - best baseline | steps above pose-warp |"
    echo "|---|---|---:|---:|---:|---:|---:|---:|---:|"
  fi
  for t in "${tracks[@]}"; do
    regions=(whole unseen)
    [ "$t" = people ] && regions+=(dynamic)
    for region in "${regions[@]}"; do
      echo "model-tables: $t $task $region" >&2
      "$occwm" eval --model "$model" --ablation --baseline pose-warp --baseline history-vote \
        --baseline motion --task "$task" --region "$region" --data "$(dir_of "$t")" \
        --threads "$threads" --json | "$py" scripts/track_rows.py model "$t" "$region"
    done
  done
  echo
done
