#!/usr/bin/env bash
# Trains the roboocc-geo head on `mini` on top of the shipped default model's tokenizer and
# world model, then exports, converts and scores it (the recipe of docs/results-mini.md
# "Geometry-grounded designs"). Every stage passes --resume: run the script again after an
# interruption and it continues from the last checkpoint of the stage it was in.
#
#   scripts/train-geo.sh [DATA_DIR] [RUN_DIR] [OUT_MODEL]
#       (defaults: data/mini runs/geo models/roboocc-geo-small)
#
# The shipped model (roboocc-geo-small, format 1.2): a 16-frame history head with the soft
# prior, trained on the voxels no history frame knows; the first 300 steps of a 600-step plain
# cross-entropy schedule (lr 1e-3, 100 warm-up steps, cosine; stopped there as the run of record was), batch 2 of
# full 60 x 60 x 36 frames, 2 torch threads. Its scores equal the untrained head's (the vote);
# docs/results-mini.md "Geometry-grounded designs" has the designs before it (one-frame heads:
# HEAD_KIND=one-frame trains the previous default, 400 of 1,600 steps at lr 2e-3).
# Environment: STEPS (300), HEAD_KIND (history), THREADS (2).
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
mkdir -p "$RUNS"
stamp() { date -u +%FT%TZ; }
if [ "${HEAD_KIND:-history}" = one-frame ]; then
  HEAD='{"block": "separable", "hidden": 16, "dilations": [1, 2, 4]}'
  echo "$(stamp) one-frame head: plain cross-entropy (${STEPS:-400} steps) in $RUNS/a"
  $PY -m occwm.train.train_geo --data "$DATA" --out "$RUNS/a" --head "$HEAD" \
    --steps 1600 --stop-at "${STEPS:-400}" --batch-size 2 --threads "$THREADS" --lr 2e-3 \
    --eval-every 400 --ckpt-every 200 --log-every 20 --resume
else
  HEAD='{"block": "separable", "hidden": 16, "dilations": [1, 2, 4], "history": 16, "prior": "soft", "empty_scale": 0.8, "head_region": "unknown", "rollout_feedback": false}'
  echo "$(stamp) history head: plain cross-entropy on unknown voxels (${STEPS:-300} steps) in $RUNS/a"
  $PY -m occwm.train.train_geo --data "$DATA" --out "$RUNS/a" --head "$HEAD" \
    --steps 600 --stop-at "${STEPS:-300}" --batch-size 2 --threads "$THREADS" --lr 1e-3 \
    --feedback-prob 0 --eval-every 300 --val-scenes 8 --ckpt-every 100 --log-every 25 --resume
fi
FINAL="$RUNS/a/geo.pt"
echo "$(stamp) export + convert -> $OUT.occwm"
$PY -m occwm.export --from-export models/roboocc-small --geo "$FINAL" --out "$OUT"
"$OCCWM" convert "$OUT" -o "$OUT.occwm" --name "$(basename "$OUT")" \
  --description "RoboOccWorld small + geometry-grounded head (roboocc-geo: 16-frame trilinear history vote), trained on the synthetic mini split" \
  --licence "MIT (weights trained by the occwm project on synthetic data)"
for task in next autoregressive; do
  echo "$(stamp) $task on $DATA val"
  "$OCCWM" eval --model "$OUT.occwm" --baseline copy-last --baseline pose-warp --task "$task" \
    --data "$DATA"
done
echo "$(stamp) done"
