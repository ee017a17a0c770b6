#!/bin/bash
# Issue 10's hand-view cells (docs/BENCHMARKS.md, "Hand-carried views in the training data"): the `make demo` data
# (one hand-carried camera per episode since 2026-12-17) against the same episodes without it, two seeds, the
# ranking model at 3,000 and 6,000 steps, every cell evaluated on the held-out clips (data/shards-eval) and on the
# held-out hand views (data/shards-hand-eval: hand poses never trained on). Resumable: finished cells
# (metrics.json) are skipped. Long (about 3 h on 2 cores); needs `make shards`.
#   nohup bash bench/hand_views.sh > bench/results/hand/log.txt 2>&1 &
# Then: .venv/bin/python bench/transfer_table.py bench/results/hand            (held-out clips)
#       .venv/bin/python bench/transfer_table.py bench/results/hand/handslice  (held-out hand views)
# The cells in docs/results were run with these commands before the switch, when data/ had no hand views and the
# hand-view data lived in data-hand/ (the same render flags, so the same clips).
set -e
cd "$(dirname "$0")/.."
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1
VR=.venv/bin/vidreward
source bench/cells.sh
C=${C:-data-concat}  # the same episodes without the hand-carried camera
R=${R:-bench/results/hand}
TASKS=reach-v3,push-v3,drawer-open-v3,drawer-close-v3,door-open-v3,button-press-v3,button-press-topdown-v3
TIME="--fps 10 --speed-range 0.2,0.5 --pause-prob 0.03"  # the Makefile's TIME_FLAGS
need_shards data/shards data/shards-eval data/shards-hand-eval
# The make-demo render flags without --hand-views: the same seed, so the same 168 episodes with one clip fewer each.
[ -f "$C/demos/labels/train.json" ] || $VR render-demos --tasks $TASKS --episodes 24 --seed 0 --cameras corner,corner3 \
  --views 2 --appearance --camera-jitter 10 --poses-per-camera 12 --episodes-per-pose 2 $TIME --size 128 \
  --val-fraction 0.1 --test-fraction 0.2 --workers 2 --output "$C/demos"
[ -f "$C/shards/manifest.parquet" ] || $VR shards --source ssv2 --input "$C/demos" --output "$C/shards" --size 64 --workers 2
evals() {  # cell: both held-out sets
  eval_once "$R/$1" data/shards-eval "$R/$1/eval"
  eval_once "$R/$1" data/shards-hand-eval "$R/handslice/$1"
}
for seed in 0 1; do
  for data in concat:$C/shards hand-views:data/shards; do
    name=${data%%:*}-s$seed shards=${data#*:}
    $VR train --shards "$shards" --output "$R/$name" --steps 3000 --seed $seed --threads 1 --resume
    evals "$name"
    long=${data%%:*}-6000steps-s$seed  # the same cell with its ranking model resumed to 6,000 steps
    [ -d "$R/$long" ] || { mkdir -p "$R/$long" && cp -r "$R/$name"/{ranking,hold_r,hold_c,discriminator,rank2reward} "$R/$long"/; }
    $VR train --shards "$shards" --output "$R/$long" --steps 6000 --seed $seed --threads 1 --models ranking --resume
    evals "$long"
  done
done
