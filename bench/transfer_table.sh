#!/bin/bash
# Issue 10's table: encoder x training data x objective, every cell evaluated on the same held-out clips (new
# episodes from corner, unseen camera corner2, egocentric gripperPOV, unseen tasks) beside the pixel and
# random-encoder baselines. Resumable: finished cells (metrics.json) are skipped. Long (about 2 h on 2 cores).
#   nohup bash bench/transfer_table.sh > bench/results/transfer/log.txt 2>&1 &
# Then: .venv/bin/python bench/eval_table.py --transfer bench/results/transfer
set -e
cd "$(dirname "$0")/.."
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1
VR=.venv/bin/vidreward
D=${D:-data-transfer}
R=${R:-bench/results/transfer}
TASKS=reach-v3,push-v3,drawer-open-v3,drawer-close-v3,door-open-v3,button-press-v3,button-press-topdown-v3
TIME="--fps 10 --speed-range 0.2,0.5 --pause-prob 0.03"  # slower, varied demonstrators: clips of 2-6 s
COMMON="--tasks $TASKS --episodes 24 --seed 0 --camera-jitter 10 --episodes-per-pose 2 $TIME \
  --size 128 --val-fraction 0.1 --test-fraction 0.2 --workers 2"
mkdir -p "$R"
render() {  # name, flags
  [ -f "$D/$1/labels/train.json" ] || $VR render-demos $COMMON $2 --output "$D/$1"
  [ -f "$D/$1-shards/manifest.parquet" ] || $VR shards --source ssv2 --input "$D/$1" --output "$D/$1-shards" --size 64 --workers 2
}
# K pose groups (each shared by 2 episodes of every task): K=3 gives 3 random view pairs in all, K=12 gives 12.
render two-cameras "--cameras corner,corner3 --poses-per-camera 3"
render multiview "--cameras corner,corner3 --views 2 --appearance --poses-per-camera 3"
render multiview-k12 "--cameras corner,corner3 --views 2 --appearance --poses-per-camera 12"
if [ ! -f "$D/eval-shards/manifest.parquet" ]; then
  [ -f "$D/eval/labels/test.json" ] || {
    $VR render-demos --tasks $TASKS --episodes 3 --seed 1 --cameras corner,corner2,gripperPOV $TIME --val-fraction 0 \
      --test-fraction 1 --size 128 --workers 2 --output "$D/eval"
    $VR render-demos --tasks window-open-v3,faucet-close-v3 --episodes 4 --seed 1 --cameras corner,corner3 $TIME \
      --val-fraction 0 --test-fraction 1 --size 128 --workers 2 --output "$D/eval"
  }
  $VR shards --source ssv2 --input "$D/eval" --output "$D/eval-shards" --size 64 --workers 2
fi
cell() {  # name, data, flags...
  name=$1 data=$2; shift 2
  [ -f "$R/$name/eval/metrics.json" ] && { echo "$name: done"; return; }
  start=$(date +%s)
  $VR train --shards "$D/$data-shards" --output "$R/$name" --resume "$@"
  $VR eval --run "$R/$name" --shards "$D/eval-shards" --split test --output "$R/$name/eval"
  echo "$name: $(( $(date +%s) - start )) s ($*)" | tee -a "$R/times.txt"
}
for data in multiview multiview-k12 two-cameras; do
  cell "lite0-frozen-$data-mv" $data --encoder efficientnet_lite0
  cell "conv-$data-mv" $data
  [ $data = multiview-k12 ] && continue  # the objective axis on the K=3 data only (CPU time)
  cell "lite0-frozen-$data-nomv" $data --encoder efficientnet_lite0 --cross-view-prob 0
  cell "conv-$data-nomv" $data --cross-view-prob 0
done
# Fine-tuning EfficientNet-Lite0 on the CPU costs about 2 s a step (x20 a frozen one): ranking and hold_r only,
# 300 steps.
cell "lite0-finetune-multiview-k12-mv" multiview-k12 --encoder efficientnet_lite0 --finetune --models ranking,hold_r \
  --steps ${FINETUNE_STEPS:-300} --val-every 100
