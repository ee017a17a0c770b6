#!/bin/bash
# RL speed with the frozen reward scored at every step (2 frames a call) against `--deferred-scoring` (a batch per
# episode), alternated pairs on one machine, nothing else running: make train's HOLD-R seed ensemble (twice), one
# HOLD-R, the ensemble's test-time views, and Rank2Reward (its ranking term anchored on the episode start).
# Needs `make train` (runs/default). Writes bench/results/rl-deferred/<run>/train.csv and prints
# "<run> <step>,<steps/s>,<reward share of step time>".
cd "$(dirname "$0")/.."
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1
out=bench/results/rl-deferred
run() {
  name=$1; shift; rm -rf "$out/$name"
  .venv/bin/vidreward rl --task drawer-open-v3 --steps 3000 --seed-steps 1000 --eval-every 3000 --eval-episodes 2 \
    --log-every 1000 --reward-run runs/default --expert-shards data/shards,data/shards-eval --output "$out/$name" \
    "$@" > "$out/$name.log" 2>&1
  echo "$name $(tail -1 "$out/$name/train.csv" | cut -d, -f1-3)"
}
mkdir -p "$out"
for k in a b; do
  run ens-step-$k --reward hold_r --plus-sparse --reward-model hold_r-ens
  run ens-deferred-$k --reward hold_r --plus-sparse --reward-model hold_r-ens --deferred-scoring
done
run single-step --reward hold_r --plus-sparse
run single-deferred --reward hold_r --plus-sparse --deferred-scoring
run rank2reward-step --reward rank2reward
run rank2reward-deferred --reward rank2reward --deferred-scoring
run tta-step --reward hold_r --plus-sparse --reward-model hold_r-ens-tta
run tta-deferred --reward hold_r --plus-sparse --reward-model hold_r-ens-tta --deferred-scoring
