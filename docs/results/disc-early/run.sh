#!/bin/bash
# The early-fused discriminator (seeds 0 and 1) and concat's seed 1, each alone on two threads with make train's
# settings for the discriminator; runs/default's (2026-12-21c) discriminator is concat's seed 0. Then the evals of all
# four and of Rank2Reward's Eq. 5 over runs/default's ranking model with each; table.md from the three metrics.json.
cd /work/main; export HF_HUB_OFFLINE=1; VR=.venv/bin/vidreward
for s in 0 1; do
  $VR train --shards data/shards --output /work/fg/disc-early-s$s --models discriminator --steps 3000 --seed $s \
    --model-pairing discriminator=early --precision auto --threads 2 --resume
done
$VR train --shards data/shards --output /work/fg/disc-concat-s1 --models discriminator --steps 3000 --seed 1 \
  --precision auto --threads 2 --resume
R=/work/fg/run-disc-early; mkdir -p $R
cp -r runs/default/discriminator runs/default/ranking runs/default/rank2reward $R/
cp -r /work/fg/disc-concat-s1/discriminator $R/discriminator-s1
for s in 0 1; do cp -r /work/fg/disc-early-s$s/discriminator $R/discriminator-early-s$s; done
for d in discriminator-s1 discriminator-early-s0 discriminator-early-s1; do
  mkdir -p $R/${d/discriminator/rank2reward}
  sed "s#../discriminator#../$d#" runs/default/rank2reward/spec.yaml > $R/${d/discriminator/rank2reward}/spec.yaml
done
touch $R/done
M=discriminator,discriminator-s1,discriminator-early-s0,discriminator-early-s1,rank2reward,rank2reward-s1,rank2reward-early-s0,rank2reward-early-s1
B=pixel,random_encoder,imagenet_lite0
$VR eval --run $R --models $M --shards data/shards-eval --split test --output $R/eval --baselines $B
$VR eval --run $R --models $M --shards data/shards-hand-eval --split test --output $R/eval-hand --baselines $B
$VR eval --run $R --models $M --shards data/shards --split test --output $R/eval-test --baselines $B
