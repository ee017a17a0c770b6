#!/bin/bash
# RL speed side by side on one machine: oracle vs rank2reward (D logit cache, memoised goal/start features),
# rendering at 128 px + shard resize + JPEG (the default) vs raw 64 px. The oracle runs render with
# --always-render (an oracle run needs no frames and by default renders none), so the ratio is the learned
# reward's own cost; `oracle-norender` is the default oracle run. Needs `make train` (runs/default).
# Writes bench/results/rl-speed/<run>/train.csv and prints "<run> <step>,<steps/s>,<reward share of step time>".
source "$(dirname "$0")/rl_timed_run.sh"
out=bench/results/rl-speed
mkdir -p "$out"
run oracle --reward oracle --always-render
run rank2reward --reward rank2reward
run oracle-b --reward oracle --always-render
run rank2reward-b --reward rank2reward
run oracle-render64 --reward oracle --always-render --render-size 64
run oracle-norender --reward oracle
