#!/bin/bash
# HOLD-R without the zoom, seeds 0-2 and their mean, beside runs/fp32's three HOLD-R seeds and their mean.
set -e
cd /work/main
export HF_HUB_OFFLINE=1
R=/work/rk/run3
mkdir -p $R
put() { [ -d "$2" ] || cp -r "$1" "$2"; }
put /work/diag/hr-nocrop/hold_r $R/hold_r
put /work/diag/hr-nocrop-s1/hold_r $R/hold_r-seed1
put /work/diag/hr-nocrop-s2/hold_r $R/hold_r-seed2
put runs/fp32/hold_r $R/hold_r-zoom
put runs/fp32/hold_r-seed1 $R/hold_r-zoom-seed1
put runs/fp32/hold_r-seed2 $R/hold_r-zoom-seed2
mkdir -p $R/hold_r-ens $R/hold_r-zoom-ens
printf 'kind: ensemble\nmembers: [../hold_r, ../hold_r-seed1, ../hold_r-seed2]\nseeds: [0, 1, 2]\n' > $R/hold_r-ens/spec.yaml
printf 'kind: ensemble\nmembers: [../hold_r-zoom, ../hold_r-zoom-seed1, ../hold_r-zoom-seed2]\nseeds: [0, 1, 2]\n' > $R/hold_r-zoom-ens/spec.yaml
touch $R/done
M=hold_r,hold_r-seed1,hold_r-seed2,hold_r-ens,hold_r-zoom,hold_r-zoom-seed1,hold_r-zoom-seed2,hold_r-zoom-ens
VR=.venv/bin/vidreward
B=pixel,random_encoder,imagenet_lite0
$VR eval --run $R --models $M --shards data/shards-eval --split test --output $R/eval --baselines $B
$VR eval --run $R --models $M --shards data/shards-hand-eval --split test --output $R/eval-hand --baselines $B
$VR eval --run $R --models $M --shards data/shards --split test --output $R/eval-test --baselines $B
$VR eval --run $R --models $M --shards /work/sweep/shards --split test --output $R/sweep --baselines pixel
.venv/bin/python bench/ensemble_table.py --eval $R/eval --hand $R/eval-hand --test $R/eval-test --sweep $R/sweep --models $M,$B > $R/table.md
cat $R/table.md
