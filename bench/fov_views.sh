#!/bin/bash
# Issue 10's field-of-view cells (docs/BENCHMARKS.md, "Random fields of view"): the `make demo` data rendered again
# with `--random-fov` (the same seed, so the same episodes, poses and appearance; only the free cameras' lenses
# differ) and the same training as `make demo` for the two models whose transfer it is meant to move (ranking at
# 6,000 steps, HOLD-R at 3,000), evaluated on the same held-out sets as runs/default. Resumable: finished steps
# are skipped. About 1 h on 2 cores; needs `make shards` and `make train` (runs/default is the comparison).
#   nohup bash bench/fov_views.sh > bench/results/fov/log.txt 2>&1 &
# Then: .venv/bin/python bench/quality_table.py bench/results/fov/fov-s0 --compare runs/default
set -e
cd "$(dirname "$0")/.."
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1
VR=.venv/bin/vidreward
source bench/cells.sh
D=${D:-data-fov}
R=${R:-bench/results/fov}
SEED=${SEED:-0}
TASKS=reach-v3,push-v3,drawer-open-v3,drawer-close-v3,door-open-v3,button-press-v3,button-press-topdown-v3
TIME="--fps 10 --speed-range 0.2,0.5 --pause-prob 0.03"  # the Makefile's TIME_FLAGS
need_shards data/shards-eval data/shards-hand-eval
[ -f "$D/demos/labels/train.json" ] || $VR render-demos --tasks $TASKS --episodes 24 --seed 0 --cameras corner,corner3 \
  --views 2 --hand-views 1 --random-fov --appearance --camera-jitter 10 --poses-per-camera 12 --episodes-per-pose 2 \
  $TIME --size 128 --val-fraction 0.1 --test-fraction 0.2 --workers 2 --output "$D/demos"
[ -f "$D/shards/manifest.parquet" ] || $VR shards --source ssv2 --input "$D/demos" --output "$D/shards" --size 64 --workers 2
run=$R/fov-s$SEED
$VR train --shards "$D/shards" --output "$run" --models ranking,hold_r --steps 3000 --model-steps ranking=6000 \
  --seed $SEED --resume
eval_cell "$run" data "$D/shards"
