#!/bin/bash
# Issue 10's budget cells (docs/BENCHMARKS.md, "Twice the step budget"): is the step budget what limits the
# `make demo` models? The `make demo` training shards and the same training as `make demo`, with every model's
# steps multiplied by X (ranking 6,000·X, HOLD-R 3,000·X; the learning rate is constant, so this is the default run
# trained longer), evaluated on the same held-out sets as runs/default. One model per process, so the two can run
# side by side in one run folder (each model has its own sub-folder); the evals run once both are done.
# Resumable: finished steps are skipped. Needs `make shards`. The committed cells (1 thread each, side by side):
#   for m in ranking hold_r; do X=2 MODEL=$m THREADS=1 nohup bash bench/budget_views.sh > bench/results/budget/log-$m.txt 2>&1 & done
# Then: .venv/bin/python bench/quality_table.py bench/results/budget/x2-s0 --compare docs/results/demo-2026-12-17
set -e
cd "$(dirname "$0")/.."
export HF_HUB_OFFLINE=1
VR=.venv/bin/vidreward
source bench/cells.sh
D=${D:-data}
R=${R:-bench/results/budget}
SEED=${SEED:-0}
X=${X:-2}
MODEL=${MODEL:-ranking}
THREADS=${THREADS:-2}
need_shards $D/shards $D/shards-eval $D/shards-hand-eval
case $MODEL in ranking) base=6000 ;; *) base=3000 ;; esac
run=$R/x$X-s$SEED
$VR train --shards "$D/shards" --output "$run" --models "$MODEL" --steps $((base * X)) --seed "$SEED" \
  --threads "$THREADS" --resume
touch "$run/$MODEL.done"
for m in ${MODELS_ALL:-ranking hold_r}; do [ -f "$run/$m.done" ] || { echo "waiting for $m: evals run when it is done"; exit 0; }; done
eval_cell "$run" "$D" "$D/shards"
