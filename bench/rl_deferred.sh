#!/bin/bash
# RL speed with the frozen reward scored at every step (2 frames a call) against `--deferred-scoring` (a batch per
# episode), alternated pairs on one machine, nothing else running: make train's HOLD-R seed ensemble (twice), one
# HOLD-R, the ensemble's test-time views, and Rank2Reward (its ranking term anchored on the episode start).
# Needs `make train` (runs/default). Writes bench/results/rl-deferred/<run>/train.csv and prints
# "<run> <step>,<steps/s>,<reward share of step time>".
source "$(dirname "$0")/rl_timed_run.sh"
out=bench/results/rl-deferred
shards=(--expert-shards data/shards,data/shards-eval)
mkdir -p "$out"
for k in a b; do
  run ens-step-$k "${shards[@]}" --reward hold_r --plus-sparse --reward-model hold_r-ens
  run ens-deferred-$k "${shards[@]}" --reward hold_r --plus-sparse --reward-model hold_r-ens --deferred-scoring
done
run single-step "${shards[@]}" --reward hold_r --plus-sparse
run single-deferred "${shards[@]}" --reward hold_r --plus-sparse --deferred-scoring
run rank2reward-step "${shards[@]}" --reward rank2reward
run rank2reward-deferred "${shards[@]}" --reward rank2reward --deferred-scoring
run tta-step "${shards[@]}" --reward hold_r --plus-sparse --reward-model hold_r-ens-tta
run tta-deferred "${shards[@]}" --reward hold_r --plus-sparse --reward-model hold_r-ens-tta --deferred-scoring
