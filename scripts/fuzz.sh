#!/usr/bin/env bash
# Runs every libFuzzer target for a bounded time, corpus seeded with real files made by the
# release build (scripts/build.sh release and scripts/build.sh fuzz first).
# Usage: scripts/fuzz.sh [seconds-per-target]
# OCCWM_FUZZ_RUNS=N: run each target for N executions instead of a time (a campaign: docs/reliability.md).
# OCCWM_FUZZ_UPDATE_CORPUS=1: merge what the run found into the committed corpus tests/fuzz/corpus/
# (libFuzzer -merge=1 keeps only inputs that add coverage). The committed corpus always seeds the run.
# A committed corpus is a folder tests/fuzz/corpus/T/ or an archive tests/fuzz/corpus/T.tar.zst (the
# model corpus: about 1,000 mutated model files of 20-60 KB that differ in few bytes: 39 MB as
# files, 0.15 MB as one zstd stream, which sees across files; the session corpus: about 1,000
# small programs).
# OCCWM_FUZZ_TARGETS="model session": run only these targets (default: sequence model session
# session-aligned snapshot).
# OCCWM_FUZZ_JOBS=N: how many targets run at once (default: one per core).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
cli="${OCCWM_CLI:-./build/tools/cli/occwm}"  # the release build's command line
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# Seeds: a few short synthetic sequences written by the real writer.
"$cli" synth --split tiny --seed 7 --frames 2 --out "$work/synth" --quiet
# and files with the observation channel, frame times and the person class (format 1.2).
"$cli" synth --split tiny --seed 7 --frames 2 --observer mono --odometry-drift --people \
  --out "$work/synth_observed" --quiet
mkdir -p "$work/corpus_sequence"
cp "$work"/synth/*/*.occseq "$work/corpus_sequence/"
for f in "$work"/synth_observed/*/*.occseq; do
  cp "$f" "$work/corpus_sequence/observed-$(basename "$f")"
done

# Seeds for the model file: tiny models of every block kind (a 4 x 4 x 2 grid, widths of a
# few channels, golden weights), exported by the reference and converted by the real
# converter, so that each fuzz input costs microseconds rather than the milliseconds a
# multi-megabyte small/paper model would.
mkdir -p "$work/corpus_model"
PYTHONPATH=tools/python OMP_NUM_THREADS=1 /usr/bin/python3 - "$work/exports" <<'PY'
import sys
from pathlib import Path
from occwm.export import export
from occwm.golden import golden_weights
from occwm.model.config import ModelConfig, TokenizerConfig, WorldModelConfig
from occwm.model.tokenizer import OccTokenizer
from occwm.model.world_model import RoboOccWorld

for variant in ("roboocc", "occworld"):
    cfg = ModelConfig("tiny", TokenizerConfig(grid=(4, 4, 2), class_embed_dim=1, decoder_voxel_dim=1,
                                              channels=(4, 4), num_res_blocks=1, num_groups=2,
                                              codebook_size=8, code_dim=4),
                      WorldModelConfig(variant=variant, codebook_size=8, code_dim=4, dim=4, enc_layers=1,
                                       mid_blocks=1, dec_layers=1, num_heads=2, ffn_dim=4, pose_hidden=4,
                                       mid_groups=2, attn_window=4))
    tok = OccTokenizer(cfg.tokenizer)
    golden_weights(tok)
    world = RoboOccWorld(cfg.world_model)
    golden_weights(world, codebook=tok.codebook.embedding.weight.detach().clone())
    export(tok.eval(), world.eval(), cfg, Path(sys.argv[1]) / variant, {"generator": "scripts/fuzz.sh seed"})
    if variant == "roboocc":  # + a format 1.2 geometry head (history, soft prior)
        import dataclasses
        import torch
        from occwm.model.config import GeoHeadConfig
        from occwm.model.geo import GeoHead
        torch.manual_seed(0)
        gcfg = GeoHeadConfig(embed_dim=2, hidden=4, dilations=(1,), history=2, prior="soft",
                             empty_scale=0.8, head_region="unknown", rollout_feedback=False)
        export(tok.eval(), world.eval(), dataclasses.replace(cfg, geo_head=gcfg),
               Path(sys.argv[1]) / "roboocc-geo", {"generator": "scripts/fuzz.sh seed"}, GeoHead(gcfg).eval())
# The aligned world model (format 1.3, no tokenizer): 13 classes, a 3-frame vote, the fusion MLP.
import torch
from occwm.export_aligned import export as export_aligned
from occwm.model.aligned import AlignedConfig, AlignedWorld
torch.manual_seed(0)
aligned = AlignedWorld(WorldModelConfig(dim=4, enc_layers=1, mid_blocks=1, dec_layers=1, num_heads=2,
                                        ffn_dim=4, pose_hidden=4, mid_groups=2, attn_window=4),
                       AlignedConfig(grid=(4, 4, 2), history=3, fusion_hidden=2, prior_known=True))
with torch.no_grad():
    for p in aligned.parameters():
        p.add_(torch.randn_like(p) * 0.3)
export_aligned(aligned.eval(), Path(sys.argv[1]) / "roboocc-aligned", "tiny",
               {"generator": "scripts/fuzz.sh seed"})
PY
for variant in roboocc occworld roboocc-geo roboocc-aligned; do
  "$cli" convert "$work/exports/$variant" -o "$work/corpus_model/tiny-$variant.occwm" >/dev/null
done

# The session fuzzer drives a Session of the tiny geometry-head model (world model + history head)
# through random call sequences; its inputs are programs (seeded from its committed corpus only).
# Target session-aligned runs the same fuzzer (and corpus) on the tiny aligned model.
cp "$work/corpus_model/tiny-roboocc-geo.occwm" "$work/session-model.occwm"
cp "$work/corpus_model/tiny-roboocc-aligned.occwm" "$work/session-aligned-model.occwm"
export OCCWM_FUZZ_SESSION_MODEL="$work/session-model.occwm"
mkdir -p "$work/corpus_session"
# The snapshot fuzzer restores snapshots into a session of the same model; it writes its own
# seed (a valid snapshot of that session) at start-up.
mkdir -p "$work/corpus_snapshot"
export OCCWM_FUZZ_SNAPSHOT_SEED="$work/corpus_snapshot/seed.occsnap"

runs="${OCCWM_FUZZ_RUNS:-0}"

# One target: unpack its committed corpus, fuzz, optionally merge back. Its report goes to
# $work/report_T; a failure leaves $work/failed_T.
run_target() {
  local target="$1"
  local base="${target%%-*}"  # session-aligned: the session fuzzer, another model
  local bin="build-fuzz/tests/fuzz/fuzz_${base}"
  local committed="tests/fuzz/corpus/${base}"
  local archive="tests/fuzz/corpus/${base}.tar.zst"
  if [ "$target" = session-aligned ]; then
    export OCCWM_FUZZ_SESSION_MODEL="$work/session-aligned-model.occwm"
  fi
  mkdir -p "$work/corpus_${target}"
  local limit
  if [ -d "$committed" ]; then
    find "$committed" -type f -exec cp {} "$work/corpus_${target}/" \;
  fi
  if [ -f "$archive" ]; then
    zstd -q -dc "$archive" >"$work/archive_${target}.tar"
    tar -x -f "$work/archive_${target}.tar" -C "$work/corpus_${target}"
  fi
  if [ "$runs" -gt 0 ]; then
    limit=(-runs="$runs")
    echo "fuzz_${target}: ${runs} executions"
  else
    limit=(-max_total_time="$seconds")
    echo "fuzz_${target}: ${seconds} s"
  fi
  if ! "$bin" "${limit[@]}" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
      "$work/corpus_${target}" >"$work/fuzz_${target}.log" 2>&1; then
    tail -50 "$work/fuzz_${target}.log"
    touch "$work/failed_${target}"
    return 0
  fi
  grep -E "DONE|stat::number_of_executed_units|stat::peak_rss_mb|Done" "$work/fuzz_${target}.log"
  grep -E "^#[0-9]+[[:space:]]+(INITED|DONE)" "$work/fuzz_${target}.log" | tail -2 || true
  if [ "${OCCWM_FUZZ_UPDATE_CORPUS:-0}" = "1" ] && [ "$target" = "$base" ]; then
    if [ -f "$archive" ] || [ "$target" != sequence ]; then
      # Re-minimise everything into a fresh folder and rewrite the archive (temporary + rename).
      mkdir -p "$work/merged_${target}"
      "$bin" -merge=1 "$work/merged_${target}" "$work/corpus_${target}" >"$work/merge_${target}.log" 2>&1
      tar -C "$work/merged_${target}" --sort=name --owner=0 --group=0 --mtime=@0 -cf "$work/merged_${target}.tar" .
      zstd -q -19 -f "$work/merged_${target}.tar" -o "$archive.tmp"
      mv "$archive.tmp" "$archive"
    else
      mkdir -p "$committed"
      "$bin" -merge=1 "$committed" "$work/corpus_${target}" >"$work/merge_${target}.log" 2>&1
    fi
    grep -E "MERGE-OUTER: [0-9]+ new files" "$work/merge_${target}.log" || true
  fi
}

# The targets run side by side, OCCWM_FUZZ_JOBS at a time (default: one per core); each keeps
# its own time or execution budget. Reports are printed in the targets' order.
targets=(${OCCWM_FUZZ_TARGETS:-sequence model session session-aligned snapshot})
max_jobs="${OCCWM_FUZZ_JOBS:-$(nproc)}"
for target in "${targets[@]}"; do
  while [ "$(jobs -rp | wc -l)" -ge "$max_jobs" ]; do wait -n || true; done
  run_target "$target" >"$work/report_${target}" 2>&1 &
done
wait
status=0
for target in "${targets[@]}"; do
  cat "$work/report_${target}"
  if [ -e "$work/failed_${target}" ]; then status=1; fi
done
exit $status
