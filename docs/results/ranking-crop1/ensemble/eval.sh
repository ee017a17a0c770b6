#!/bin/bash
# make train's new default (runs/default): the orbit sweep for the two models that changed; then a ranking seed
# ensemble (crop 1) probe: runs/default/ranking (seed 0), /work/diag/nocrop6k-s1 (seed 1), /work/diag/nocrop6k
# (seed 0 trained on one thread: another floating-point draw of seed 0).
set -e
cd /work/main
export HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1
VR=.venv/bin/vidreward

$VR eval --run runs/default --models ranking,rank2reward --shards /work/sweep/shards --split test --output runs/default/sweep --baselines pixel
R=/work/rk/run4
put() { [ -d "$2" ] || cp -r "$1" "$2"; }
put runs/default/ranking $R/ranking
put /work/diag/nocrop6k-s1/ranking $R/ranking-seed1
put /work/diag/nocrop6k/ranking $R/ranking-1thread
mkdir -p $R/ranking-ens $R/ranking-ens3
printf 'kind: ensemble\nmembers: [../ranking, ../ranking-seed1]\nseeds: [0, 1]\n' > $R/ranking-ens/spec.yaml
printf 'kind: ensemble\nmembers: [../ranking, ../ranking-seed1, ../ranking-1thread]\nseeds: [0, 1, 0]\n' > $R/ranking-ens3/spec.yaml
touch $R/done
M=ranking,ranking-seed1,ranking-1thread,ranking-ens,ranking-ens3
B=pixel,random_encoder,imagenet_lite0
$VR eval --run $R --models $M --shards data/shards-eval --split test --output $R/eval --baselines $B
$VR eval --run $R --models $M --shards data/shards --split test --output $R/eval-test --baselines $B
$VR eval --run $R --models $M --shards data/shards-hand-eval --split test --output $R/eval-hand --baselines $B
$VR eval --run $R --models $M --shards /work/sweep/shards --split test --output $R/sweep --baselines pixel
.venv/bin/python bench/ensemble_table.py --eval $R/eval --hand $R/eval-hand --test $R/eval-test --sweep $R/sweep --models $M,$B > $R/table.md
cat $R/table.md
