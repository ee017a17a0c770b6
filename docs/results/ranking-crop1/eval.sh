#!/bin/bash
# Every model trained without the zoom beside make train's fp32 models (runs/fp32) of the same seed, one run folder.
set -e
cd /work/main
export HF_HUB_OFFLINE=1
R=/work/rk/run2
mkdir -p $R
put() { [ -d "$2" ] || cp -r "$1" "$2"; }
put /work/diag/nocrop6k/ranking $R/ranking
put /work/diag/nocrop6k-s1/ranking $R/ranking-seed1
put runs/fp32/ranking $R/ranking-zoom
put runs/fp32/ranking-seed1 $R/ranking-zoom-seed1
put /work/diag/hr-nocrop/hold_r $R/hold_r
put runs/fp32/hold_r $R/hold_r-zoom
[ ! -d /work/diag/hc-nocrop/hold_c ] || put /work/diag/hc-nocrop/hold_c $R/hold_c
put runs/fp32/hold_c $R/hold_c-zoom
put runs/fp32/discriminator $R/discriminator
for v in "" "-seed1"; do
  mkdir -p $R/rank2reward$v $R/rank2reward-zoom$v
  sed "s#\.\./ranking\$#../ranking$v#" runs/fp32/rank2reward/spec.yaml > $R/rank2reward$v/spec.yaml
  sed "s#\.\./ranking\$#../ranking-zoom$v#" runs/fp32/rank2reward/spec.yaml > $R/rank2reward-zoom$v/spec.yaml
done
touch $R/done
M=$(cd $R && ls -d */ | tr -d / | grep -v '^eval\|^sweep' | paste -sd,)
echo "models: $M"
VR=.venv/bin/vidreward
B=pixel,random_encoder,imagenet_lite0
$VR eval --run $R --models $M --shards data/shards-eval --split test --output $R/eval --baselines $B
$VR eval --run $R --models $M --shards data/shards --split test --output $R/eval-test --baselines $B
$VR eval --run $R --models $M --shards data/shards-hand-eval --split test --output $R/eval-hand --baselines $B
$VR eval --run $R --models $M --shards /work/sweep/shards --split test --output $R/sweep --baselines pixel
for g in "ranking,ranking-zoom,ranking-seed1,ranking-zoom-seed1,rank2reward,rank2reward-zoom,rank2reward-seed1,rank2reward-zoom-seed1" \
         "hold_r,hold_r-zoom,hold_c,hold_c-zoom"; do
  .venv/bin/python bench/ensemble_table.py --eval $R/eval --hand $R/eval-hand --test $R/eval-test --sweep $R/sweep --models $g,$B
  echo
done > $R/table.md
cat $R/table.md
