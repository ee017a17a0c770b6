#!/bin/bash
# Evals of the HOLD-R future-goal probe and the ranking seed-1 probe, each once its training ends.
cd /work/main
export HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1
VR=.venv/bin/vidreward; B=pixel,random_encoder,imagenet_lite0
ev() {  # run folder, models
  $VR eval --run $1 --models $2 --shards data/shards-eval --split test --output $1/eval --baselines $B
  $VR eval --run $1 --models $2 --shards data/shards --split test --output $1/eval-test --baselines $B
  $VR eval --run $1 --models $2 --shards data/shards-hand-eval --split test --output $1/eval-hand --baselines $B
  $VR eval --run $1 --models $2 --shards /work/sweep/shards --split test --output $1/sweep --baselines pixel
  .venv/bin/python bench/ensemble_table.py --eval $1/eval --hand $1/eval-hand --test $1/eval-test --sweep $1/sweep --models $2,$B > $1/table.md
}
while ! grep -q "^train: hold_r" /work/fg/hr-fg05.log; do sleep 20; done
R=/work/fg/run-hr; mkdir -p $R; cp -r /work/fg/hr-fg05/hold_r $R/hold_r-fg05; cp -r runs/default/hold_r $R/hold_r; touch $R/done
ev $R hold_r,hold_r-fg05
while ! grep -q "^train: ranking" /work/fg/rank-fg05-s1.log; do sleep 20; done
R=/work/fg/run-s1; mkdir -p $R; cp -r /work/fg/rank-fg05-s1/ranking $R/ranking-fg05-seed1; cp -r /work/diag/nocrop6k-s1/ranking $R/ranking-seed1; touch $R/done
ev $R ranking-seed1,ranking-fg05-seed1
