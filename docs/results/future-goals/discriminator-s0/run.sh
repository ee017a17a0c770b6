#!/bin/bash
# The discriminator with future goals (two threads, alone: runs/default/discriminator is its exact control), then its evals.
cd /work/main; export HF_HUB_OFFLINE=1
.venv/bin/vidreward train --shards data/shards --output /work/fg/disc-fg05 --models discriminator --steps 3000 \
  --future-goals discriminator=0.5 --precision auto --threads 2 --resume   # stopped at 1,250 steps once and resumed
R=/work/fg/run-disc; mkdir -p $R; cp -r runs/default/discriminator runs/default/ranking runs/default/rank2reward $R/
cp -r /work/fg/disc-fg05/discriminator $R/discriminator-fg05; mkdir -p $R/rank2reward-fg05
sed 's#../discriminator#../discriminator-fg05#' runs/default/rank2reward/spec.yaml > $R/rank2reward-fg05/spec.yaml; touch $R/done
export HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1
R=/work/fg/run-disc; M=discriminator,discriminator-fg05,rank2reward,rank2reward-fg05; B=pixel,random_encoder,imagenet_lite0; VR=.venv/bin/vidreward
$VR eval --run $R --models $M --shards data/shards-eval --split test --output $R/eval --baselines $B
$VR eval --run $R --models $M --shards data/shards --split test --output $R/eval-test --baselines $B
$VR eval --run $R --models $M --shards data/shards-hand-eval --split test --output $R/eval-hand --baselines $B
