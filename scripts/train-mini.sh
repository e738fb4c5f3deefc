#!/usr/bin/env bash
# Trains the `small` preset on `mini` (tokenizer, then the world-model variants) and evaluates
# them on mini val. Every stage passes --resume: run the script again after an interruption and
# it continues from the last checkpoint of the stage it was in.
#
#   scripts/train-mini.sh [DATA_DIR] [RUN_DIR]      (defaults: data/mini runs/mini)
#
# Environment: TOK_STEPS (2400), WORLD_STEPS (800), VARIANTS ("roboocc occworld hsta-only
# ccsa-only"), TOK_DIR (RUN_DIR/tok: point it at another run's tokenizer to train only world
# models on it, e.g. the longer schedule of docs/results-mini.md:
#   WORLD_STEPS=2560 VARIANTS="roboocc occworld" TOK_DIR=runs/mini/tok \
#     scripts/train-mini.sh data/mini runs/mini-long
#
# Schedule (chosen to fit the 2-core machine, docs/training.md "Results"): stage 1 2,400 steps
# of batch 4; stage 2 WORLD_STEPS steps of one 17-frame window per variant, two variants at a
# time (one torch thread each; the variants alternate between the two workers). The commands and
# the wall time of each stage are in RUN_DIR/*.out and RUN_DIR/*/log.jsonl.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-data/mini}
RUNS=${2:-runs/mini}
PY=/usr/bin/python3
export PYTHONPATH=tools/python
export OCCWM_BIN=${OCCWM_BIN:-build/tools/cli/occwm}
TOK_STEPS=${TOK_STEPS:-2400}
WORLD_STEPS=${WORLD_STEPS:-800}
TOK=${TOK_DIR:-$RUNS/tok}
read -r -a VARS <<<"${VARIANTS:-roboocc occworld hsta-only ccsa-only}"
mkdir -p "$RUNS"

stamp() { date -u +%FT%TZ; }
echo "$(stamp) stage 1: tokenizer ($TOK_STEPS steps) in $TOK"
$PY -m occwm.train.train_tokenizer --data "$DATA" --preset small --out "$TOK" \
  --steps "$TOK_STEPS" --batch-size 4 --restart-every 100 \
  --model-overrides '{"tokenizer": {"usage_decay": 0.97}}' \
  --eval-every 800 --ckpt-every 200 --resume

world() {
  $PY -m occwm.train.train_world --data "$DATA" --tokenizer "$TOK/tokenizer.pt" \
    --preset small --variant "$1" --out "$RUNS/$1" --steps "$WORLD_STEPS" \
    --eval-every 800 --ckpt-every 200 --resume >>"$RUNS/$1.out" 2>&1
}
# Two workers, one torch thread each, taking the variants in turn. The token cache (train + val)
# is built once by the first variant; the second worker starts when both files exist.
worker() { for v in "$@"; do echo "$(stamp) stage 2: $v ($WORLD_STEPS steps)"; world "$v"; done; }
first=() second=()
for i in "${!VARS[@]}"; do
  if ((i % 2 == 0)); then first+=("${VARS[$i]}"); else second+=("${VARS[$i]}"); fi
done
worker "${first[@]}" & w1=$!
while [ "$(ls "$TOK"/token_cache/tokens-*.pt 2>/dev/null | wc -l)" -lt 2 ]; do
  kill -0 $w1 2>/dev/null || break; sleep 10
done
w2=
if ((${#second[@]})); then worker "${second[@]}" & w2=$!; fi
wait $w1
if [ -n "$w2" ]; then wait "$w2"; fi

echo "$(stamp) evaluation"
W=()
for v in "${VARS[@]}"; do W+=(--world "$v=$RUNS/$v/world.pt"); done
for task in recon next autoregressive; do
  $PY -m occwm.evaluate --data "$DATA" --tokenizer "$TOK/tokenizer.pt" "${W[@]}" \
    --task $task --json "$RUNS/$task.json" --markdown "$RUNS/$task.md"
done
# Lower-variance next-state numbers: every 17-frame window on a stride of 16 over all 100 frames.
$PY -m occwm.evaluate --data "$DATA" --tokenizer "$TOK/tokenizer.pt" "${W[@]}" \
  --task next --sliding --json "$RUNS/next-sliding.json" --markdown "$RUNS/next-sliding.md"
echo "$(stamp) done"
