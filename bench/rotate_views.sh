#!/bin/bash
# Issue 10's rotation cells (docs/BENCHMARKS.md, "In-plane rotation as augmentation"): the `make demo` training
# shards and the same training as `make demo` for ranking (6,000 steps) and HOLD-R (3,000), with every training
# frame rotated by up to ROT degrees (`train --rotate`), evaluated on the same held-out sets as runs/default, then
# probed upside down (bench/rotation_probe.py). Resumable: finished steps are skipped. Two cells side by side
# at one thread each took about 50 min each (alone on 2 cores: about make demo's 31 min for these two models); needs `make shards`. The committed cells:
#   for r in 30 180; do ROT=$r THREADS=1 nohup bash bench/rotate_views.sh > bench/results/rotate/log-rot$r.txt 2>&1 & done
# Then: .venv/bin/python bench/quality_table.py bench/results/rotate/rot180-s0 --compare docs/results/demo-2026-12-17
set -e
cd "$(dirname "$0")/.."
export HF_HUB_OFFLINE=1
VR=.venv/bin/vidreward
source bench/cells.sh
D=${D:-data}
R=${R:-bench/results/rotate}
SEED=${SEED:-0}
ROT=${ROT:-180}
THREADS=${THREADS:-2}
need_shards $D/shards $D/shards-eval $D/shards-hand-eval
run=$R/rot$ROT-s$SEED
$VR train --shards "$D/shards" --output "$run" --models ranking,hold_r --steps 3000 --model-steps ranking=6000 \
  --rotate "$ROT" --seed "$SEED" --threads "$THREADS" --resume
eval_cell "$run" "$D" "$D/shards"
[ -f "$run/rotation.md" ] || .venv/bin/python bench/rotation_probe.py --run "$run" --models ranking,hold_r --shards $D/shards-eval \
  > "$run/rotation.md"
