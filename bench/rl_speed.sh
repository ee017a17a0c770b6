#!/bin/bash
# RL speed side by side: oracle vs rank2reward (logit cache), render 128 (new default) vs 64 (old).
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl HF_HUB_OFFLINE=1
run() { name=$1; shift; rm -rf bench/results/rl-speed/$name; .venv/bin/vidreward rl --task drawer-open-v3 --steps 3000 --seed-steps 1000 --eval-every 3000 --eval-episodes 2 --log-every 1000 --reward-run runs/default --output bench/results/rl-speed/$name "$@" > bench/results/rl-speed/$name.log 2>&1; echo "$name $(tail -1 bench/results/rl-speed/$name/train.csv | cut -d, -f1-2)"; }
mkdir -p bench/results/rl-speed
run oracle128 --reward oracle
run r2r128 --reward rank2reward
run oracle64 --reward oracle --render-size 64
run r2r128b --reward rank2reward
run oracle128b --reward oracle
