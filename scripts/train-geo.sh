#!/usr/bin/env bash
# Trains the roboocc-geo head on `mini` on top of the shipped default model's tokenizer and
# world model, then exports, converts and scores it (the recipe of docs/results-mini.md
# "Geometry-grounded designs"). Every stage passes --resume: run the script again after an
# interruption and it continues from the last checkpoint of the stage it was in.
#
#   scripts/train-geo.sh [DATA_DIR] [RUN_DIR] [OUT_MODEL]
#       (defaults: data/mini runs/geo models/roboocc-geo-small)
#
# Stage A (the shipped model, roboocc-geo-small): the first 400 steps of a 1,600-step plain
# cross-entropy schedule (lr 2e-3, cosine; stopped there as the run of record was), batch 2 of
# full 60 x 60 x 36 frames, 2 torch threads. Stage B (B_STEPS > 0; the experiment of
# docs/results-mini.md, not shipped): 1,400 more steps from stage A's weights with class weights
# (train voxel share)^-0.4, lr 1.5e-3: +1.7 IoU, -0.9 mIoU next-state, -5.0 mIoU autoregressive.
# Environment: A_STEPS (400), B_STEPS (0), THREADS (2).
# (The sample stream is reseeded at every checkpoint, so --ckpt-every is part of the recipe.)
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-data/mini}
RUNS=${2:-runs/geo}
OUT=${3:-models/roboocc-geo-small}
PY=/usr/bin/python3
export PYTHONPATH=tools/python
OCCWM=${OCCWM_BIN:-build/tools/cli/occwm}
THREADS=${THREADS:-2}
HEAD='{"block": "separable", "hidden": 16, "dilations": [1, 2, 4]}'
mkdir -p "$RUNS"
stamp() { date -u +%FT%TZ; }

echo "$(stamp) stage A: plain cross-entropy (${A_STEPS:-400} steps) in $RUNS/a"
$PY -m occwm.train.train_geo --data "$DATA" --out "$RUNS/a" --head "$HEAD" \
  --steps 1600 --stop-at "${A_STEPS:-400}" --batch-size 2 --threads "$THREADS" --lr 2e-3 \
  --eval-every 400 --ckpt-every 200 --log-every 20 --resume
FINAL="$RUNS/a/geo.pt"
if [ "${B_STEPS:-0}" -gt 0 ]; then
  echo "$(stamp) stage B: class-weighted cross-entropy ($B_STEPS steps) in $RUNS/b"
  $PY -m occwm.train.train_geo --data "$DATA" --out "$RUNS/b" --head "$HEAD" \
    --init "$RUNS/a/geo.pt" --class-weight-power 0.4 --steps "$B_STEPS" \
    --warmup-steps 50 --batch-size 2 --threads "$THREADS" --lr 1.5e-3 \
    --eval-every 350 --val-scenes 8 --ckpt-every 175 --log-every 25 --resume
  FINAL="$RUNS/b/geo.pt"
fi
echo "$(stamp) export + convert -> $OUT.occwm"
$PY -m occwm.export --from-export models/roboocc-small --geo "$FINAL" --out "$OUT"
"$OCCWM" convert "$OUT" -o "$OUT.occwm" --name "$(basename "$OUT")" \
  --description "RoboOccWorld small + geometry-grounded head (roboocc-geo), trained on the synthetic mini split" \
  --licence "MIT (weights trained by the occwm project on synthetic data)"
for task in next autoregressive; do
  echo "$(stamp) $task on $DATA val"
  "$OCCWM" eval --model "$OUT.occwm" --baseline copy-last --baseline pose-warp --task "$task" \
    --data "$DATA"
done
echo "$(stamp) done"
