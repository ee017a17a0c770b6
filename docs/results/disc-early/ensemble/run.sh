#!/bin/bash
# The early-fused discriminator's seed 2 and the mean of the three early seeds (and Rank2Reward over it).
cd /work/main
export HF_HUB_OFFLINE=1
VR=.venv/bin/vidreward
$VR train --shards data/shards --output /work/fg/disc-early-s2 --models discriminator --steps 3000 --seed 2 \
  --model-pairing discriminator=early --precision auto --threads 2 --resume > /work/fg/disc-early-s2.log 2>&1
R=/work/fg/run-disc-ens; mkdir -p $R
cp -r runs/default-21c/ranking $R/ranking
for s in 0 1 2; do cp -r /work/fg/disc-early-s$s/discriminator $R/discriminator-early-s$s; done
mkdir -p $R/discriminator-early-ens $R/rank2reward-early-s2 $R/rank2reward-early-ens
printf 'kind: ensemble\nmembers: [../discriminator-early-s0, ../discriminator-early-s1, ../discriminator-early-s2]\nseeds: [0, 1, 2]\n' > $R/discriminator-early-ens/spec.yaml
sed "s#../discriminator#../discriminator-early-s2#" runs/default-21c/rank2reward/spec.yaml > $R/rank2reward-early-s2/spec.yaml
sed "s#../discriminator#../discriminator-early-ens#" runs/default-21c/rank2reward/spec.yaml > $R/rank2reward-early-ens/spec.yaml
touch $R/done
M=discriminator-early-s0,discriminator-early-s1,discriminator-early-s2,discriminator-early-ens,rank2reward-early-s2,rank2reward-early-ens
B=pixel,random_encoder,imagenet_lite0
OMP_NUM_THREADS=1 $VR eval --run $R --models $M --shards data/shards-eval --split test --output $R/eval --baselines $B > /work/fg/ev-ens.log 2>&1 &
OMP_NUM_THREADS=1 $VR eval --run $R --models $M --shards data/shards-hand-eval --split test --output $R/eval-hand --baselines $B > /work/fg/ev-ensb.log 2>&1 &
wait
$VR eval --run $R --models $M --shards data/shards --split test --output $R/eval-test --baselines $B >> /work/fg/ev-ens.log 2>&1
echo done > /work/fg/queue9.done
