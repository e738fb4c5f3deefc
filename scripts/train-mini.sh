#!/usr/bin/env bash
# Trains the `small` preset on `mini` (tokenizer, then the four world-model variants) and
# evaluates them on mini val. Every stage passes --resume: run the script again after an
# interruption and it continues from the last checkpoint of the stage it was in.
#
#   scripts/train-mini.sh [DATA_DIR] [RUN_DIR]      (defaults: data/mini runs/mini)
#
# Schedule (chosen to fit the 2-core machine, docs/training.md "Results"): stage 1 2,400 steps
# of batch 4; stage 2 800 steps of one 17-frame window per variant, two variants at a time
# (one torch thread each). The commands and the wall time of each stage are in RUN_DIR/*.out
# and RUN_DIR/*/log.jsonl.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-data/mini}
RUNS=${2:-runs/mini}
PY=/usr/bin/python3
export PYTHONPATH=tools/python
export OCCWM_BIN=${OCCWM_BIN:-build/tools/cli/occwm}
TOK_STEPS=${TOK_STEPS:-2400}
WORLD_STEPS=${WORLD_STEPS:-800}
mkdir -p "$RUNS"

stamp() { date -u +%FT%TZ; }
echo "$(stamp) stage 1: tokenizer ($TOK_STEPS steps)"
$PY -m occwm.train.train_tokenizer --data "$DATA" --preset small --out "$RUNS/tok" \
  --steps "$TOK_STEPS" --batch-size 4 --restart-every 100 \
  --model-overrides '{"tokenizer": {"usage_decay": 0.97}}' \
  --eval-every 800 --ckpt-every 200 --resume

world() {
  $PY -m occwm.train.train_world --data "$DATA" --tokenizer "$RUNS/tok/tokenizer.pt" \
    --preset small --variant "$1" --out "$RUNS/$1" --steps "$WORLD_STEPS" \
    --eval-every 800 --ckpt-every 200 --resume >>"$RUNS/$1.out" 2>&1
}
# Two workers, one torch thread each: roboocc then hsta-only, occworld then ccsa-only. The token
# cache (train + val) is built once by the first variant; the second worker starts when both
# files exist.
worker() { for v in "$@"; do echo "$(stamp) stage 2: $v"; world "$v"; done; }
worker roboocc hsta-only & w1=$!
while [ "$(ls "$RUNS"/tok/token_cache/tokens-*.pt 2>/dev/null | wc -l)" -lt 2 ]; do
  kill -0 $w1 2>/dev/null || break; sleep 10
done
worker occworld ccsa-only & w2=$!
wait $w1; wait $w2

echo "$(stamp) evaluation"
W=(--world "roboocc=$RUNS/roboocc/world.pt" --world "occworld=$RUNS/occworld/world.pt"
   --world "ccsa-only=$RUNS/ccsa-only/world.pt" --world "hsta-only=$RUNS/hsta-only/world.pt")
for task in recon next autoregressive; do
  $PY -m occwm.evaluate --data "$DATA" --tokenizer "$RUNS/tok/tokenizer.pt" "${W[@]}" \
    --task $task --json "$RUNS/$task.json" --markdown "$RUNS/$task.md"
done
# Lower-variance next-state numbers: every 17-frame window on a stride of 16 over all 100 frames.
$PY -m occwm.evaluate --data "$DATA" --tokenizer "$RUNS/tok/tokenizer.pt" "${W[@]}" \
  --task next --sliding --json "$RUNS/next-sliding.json" --markdown "$RUNS/next-sliding.md"
echo "$(stamp) done"
