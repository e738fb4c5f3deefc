#!/usr/bin/env bash
# The recipe of the aligned world model (variant roboocc-aligned; docs/results-mini.md "Aligned
# world model", docs/training.md): the benchmark's tracks, the training caches, the stages
# A -> B -> C -> G (each starting from the one before; G is the shipped roboocc-aligned-small),
# export and conversion; WITH_D=1 also trains design D (not shipped) after C. Every step skips
# what exists and every stage passes --resume: run the script again after an interruption and it
# continues where it stopped.
#
#   scripts/train-aligned.sh [DATA_ROOT] [RUN_ROOT] [OUT_MODEL]
#       (defaults: data runs models/roboocc-aligned-small)
#
# Stages (mini train of gt, view, mono and people, batch 2, 2 torch threads, class-weighted CE):
#   A  the world model over the aligned history, log prior: 350 steps of a 900-step schedule
#   B  + the per-voxel fusion MLP (16 hidden): 300 steps
#   C  + the prior over the known mass (prior_known): 300 steps
#   G  + the residual gate (gate_power 2: the world model's residual times (1 - m)^2, m the
#      vote's class mass): 300 steps, lr 5e-4
#   D  + voxel context in the fusion (separable 3x3x3 blocks, dilations 1 and 2): 240 steps
#      (WITH_D=1 only; it did not pay for its cost, docs/results-mini.md)
# Environment: THREADS (2), WITH_D (0). The sample stream is reseeded at every checkpoint, so --ckpt-every is
# part of the recipe.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-data}
RUNS=${2:-runs}
OUT=${3:-models/roboocc-aligned-small}
PY=/usr/bin/python3
export PYTHONPATH=tools/python
OCCWM=${OCCWM_BIN:-build/tools/cli/occwm}
THREADS=${THREADS:-2}
CACHE="$RUNS/aligned-cache"
stamp() { date -u +%FT%TZ; }

# The tracks (mono-drift: val only, never trained on).
[ -f "$DATA/mini/index.json" ] || "$OCCWM" synth --split mini --seed 1 --out "$DATA/mini" --quiet
for t in view mono people; do
  [ -f "$DATA/mini-$t/index.json" ] ||
    "$OCCWM" synth --track "mini-$t" --seed 1 --out "$DATA/mini-$t" --quiet
done
[ -d "$DATA/mini-mono-drift/val" ] ||
  "$OCCWM" synth --track mini-mono-drift --seed 1 --only val --out "$DATA/mini-mono-drift" --quiet

# The caches of every step's inputs (54 MB per scene and track).
cache() {  # TRACK DATA_DIR SPLIT
  [ -f "$CACHE/$1-$3/meta.json" ] && return 0
  echo "$(stamp) cache $1 $3" >&2
  nice "$PY" -m occwm.train.aligned_cache --data "$2" --split "$3" --out "$CACHE/$1-$3" --workers 2
}
for split in train val; do
  cache gt "$DATA/mini" "$split"
  for t in view mono people; do cache "$t" "$DATA/mini-$t" "$split"; done
done
cache mono-drift "$DATA/mini-mono-drift" val

common=(--data "$CACHE" --tracks gt,view,mono,people --batch-size 2 --threads "$THREADS"
        --log-every 10 --val-scenes 4 --resume)
world='{"dim": 32, "enc_layers": 2, "mid_blocks": 2, "dec_layers": 2, "num_heads": 2, "ffn_dim": 64, "pose_hidden": 32}'
stage() {  # NAME ARGS...
  local name="$1"
  shift
  echo "$(stamp) stage $name" >&2
  nice "$PY" -m occwm.train.train_aligned "${common[@]}" --world "$world" --out "$RUNS/aligned-$name" "$@"
}
stage A --steps 900 --stop-at 350 --warmup-steps 50 --lr 1e-3 --decoded-steps 8 --eval-every 300 \
  --ckpt-every 50
stage B --init "$RUNS/aligned-A/aligned.pt" --aligned '{"fusion_hidden": 16}' --steps 300 \
  --warmup-steps 20 --lr 7e-4 --decoded-steps 4 --eval-every 0 --ckpt-every 50
stage C --init "$RUNS/aligned-B/aligned.pt" --aligned '{"fusion_hidden": 16, "prior_known": true}' \
  --steps 300 --warmup-steps 20 --lr 7e-4 --decoded-steps 4 --eval-every 0 --ckpt-every 50
stage G --init "$RUNS/aligned-C/aligned.pt" \
  --aligned '{"fusion_hidden": 16, "prior_known": true, "gate_power": 2.0}' \
  --steps 300 --warmup-steps 20 --lr 5e-4 --decoded-steps 4 --eval-every 0 --ckpt-every 50
if [ "${WITH_D:-0}" = 1 ]; then
  stage D --init "$RUNS/aligned-C/aligned.pt" \
    --aligned '{"fusion_hidden": 16, "prior_known": true, "fusion_dilations": [1, 2]}' \
    --steps 240 --warmup-steps 10 --lr 5e-4 --decoded-steps 3 --eval-every 0 --ckpt-every 40
fi

"$PY" -m occwm.export_aligned --model "$RUNS/aligned-G/aligned.pt" --out "$OUT" --name aligned-small
"$OCCWM" convert "$OUT" -o "$OUT.occwm" --name "$(basename "$OUT")"
echo "$(stamp) done: $OUT.occwm; score it with scripts/model-tables.sh $OUT.occwm" >&2
