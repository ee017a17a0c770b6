#!/bin/bash
# After the ranking future-goal probe: HOLD-R with future goals (seed 0, 1 thread) and the ranking probe's eval.
cd /work/main
export HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1
while ! grep -q "^train: ranking" /work/fg/rank-fg05.log; do sleep 20; done
.venv/bin/vidreward train --shards data/shards --output /work/fg/hr-fg05 --models hold_r --steps 6000 --future-goals hold_r=0.5 \
  --precision auto --threads 1 --resume > /work/fg/hr-fg05.log 2>&1 &
R=/work/fg/run; mkdir -p $R
[ -d $R/ranking-fg05 ] || cp -r /work/fg/rank-fg05/ranking $R/ranking-fg05
[ -d $R/ranking ] || cp -r runs/default/ranking $R/ranking
[ -d $R/ranking-1thread ] || cp -r /work/diag/nocrop6k/ranking $R/ranking-1thread
touch $R/done
M=ranking,ranking-1thread,ranking-fg05; B=pixel,random_encoder,imagenet_lite0; VR=.venv/bin/vidreward
$VR eval --run $R --models $M --shards data/shards-eval --split test --output $R/eval --baselines $B
$VR eval --run $R --models $M --shards data/shards --split test --output $R/eval-test --baselines $B
$VR eval --run $R --models $M --shards data/shards-hand-eval --split test --output $R/eval-hand --baselines $B
$VR eval --run $R --models $M --shards /work/sweep/shards --split test --output $R/sweep --baselines pixel
.venv/bin/python bench/ensemble_table.py --eval $R/eval --hand $R/eval-hand --test $R/eval-test --sweep $R/sweep --models $M,$B > $R/table.md
wait
