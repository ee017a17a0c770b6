#!/bin/bash
# Issue 10's early-fusion cells (docs/BENCHMARKS.md, "Early fusion"): the `make train` recipe on the `make demo`
# shards with `--pairing early` (a frame and its goal stacked as one 6-channel image into the conv encoder) instead
# of concat, evaluated on the same held-out sets as runs/default. HOLD-C has no goal-conditioned head (pairing does
# not touch it), so seed 0 takes runs/default's HOLD-C checkpoint (`HOLD_C_FROM`; the same seed and recipe) for its
# rows, and every cell trains the other three. Resumable. Needs `make shards`. The committed cells (two seeds side by side, 1 thread each):
#   for s in 0 1; do SEED=$s THREADS=1 nohup bash bench/early_fusion.sh > bench/results/early/log-s$s.txt 2>&1 & done
# PAIRING=early_concat MODELS=ranking,hold_r: the pair's encoding and concat's per-frame features side by side.
# Then: .venv/bin/python bench/quality_table.py bench/results/early/early-s0 --compare bench/results/early/early-s1 \
#   --compare docs/results/demo-2026-12-19-bf16 --compare docs/results/demo-2026-12-17b
set -e
cd "$(dirname "$0")/.."
export HF_HUB_OFFLINE=1
VR=.venv/bin/vidreward
source bench/cells.sh
D=${D:-data}
R=${R:-bench/results/early}
SEED=${SEED:-0}
THREADS=${THREADS:-2}
PAIRING=${PAIRING:-early}
HOLD_C_FROM=${HOLD_C_FROM-$([ "$SEED" = 0 ] && echo runs/default/hold_c || true)}
need_shards $D/shards $D/shards-eval $D/shards-hand-eval
run=$R/$PAIRING-s$SEED
$VR train --shards "$D/shards" --output "$run" --models "${MODELS:-ranking,hold_r,discriminator}" --steps 3000 \
  --model-steps ranking=6000 --seed "$SEED" --pairing "$PAIRING" --precision auto --threads "$THREADS" --resume
if [ -n "$HOLD_C_FROM" ] && [ -d "$HOLD_C_FROM" ] && [ ! -e "$run/hold_c" ]; then cp -r "$HOLD_C_FROM" "$run/hold_c"; fi
eval_cell "$run" "$D" "$D/shards"
