#!/bin/bash
# HOLD-R with future goals, three seeds and their mean, beside runs/default's three seeds and their mean.
cd /work/main
export HF_HUB_OFFLINE=1
while ! grep -q "^train: hold_r" /work/fg/hr-fg05-s1.log || ! grep -q "^train: hold_r" /work/fg/hr-fg05-s2.log; do sleep 15; done
R=/work/fg/run-hr3; mkdir -p $R
cp -r /work/fg/hr-fg05/hold_r $R/hold_r-fg05
cp -r /work/fg/hr-fg05-s1/hold_r $R/hold_r-fg05-seed1
cp -r /work/fg/hr-fg05-s2/hold_r $R/hold_r-fg05-seed2
for f in hold_r hold_r-seed1 hold_r-seed2; do cp -r runs/default/$f $R/$f; done
mkdir -p $R/hold_r-ens $R/hold_r-fg05-ens
printf 'kind: ensemble\nmembers: [../hold_r, ../hold_r-seed1, ../hold_r-seed2]\nseeds: [0, 1, 2]\n' > $R/hold_r-ens/spec.yaml
printf 'kind: ensemble\nmembers: [../hold_r-fg05, ../hold_r-fg05-seed1, ../hold_r-fg05-seed2]\nseeds: [0, 1, 2]\n' > $R/hold_r-fg05-ens/spec.yaml
touch $R/done
M=hold_r,hold_r-seed1,hold_r-seed2,hold_r-ens,hold_r-fg05,hold_r-fg05-seed1,hold_r-fg05-seed2,hold_r-fg05-ens
B=pixel,random_encoder,imagenet_lite0; VR=.venv/bin/vidreward
$VR eval --run $R --models $M --shards data/shards-eval --split test --output $R/eval --baselines $B &
$VR eval --run $R --models $M --shards data/shards-hand-eval --split test --output $R/eval-hand --baselines $B &
wait
$VR eval --run $R --models $M --shards data/shards --split test --output $R/eval-test --baselines $B &
$VR eval --run $R --models $M --shards /work/sweep/shards --split test --output $R/sweep --baselines pixel &
wait
.venv/bin/python bench/ensemble_table.py --eval $R/eval --hand $R/eval-hand --test $R/eval-test --sweep $R/sweep --models $M,$B > $R/table.md
