#!/bin/bash
# Half the training episodes start with the hand anywhere in the workspace: `make demo`'s 24 episodes per task (every
# one from the task's own hand start) plus 24 more per task rendered with the same flags and `--start-anywhere`, in
# the same 12 pose groups (episodes 24-47 of seed 0, so they share the first 24's camera poses, random views and
# appearance: 4 episodes per group). Every expert clip of the default data starts from one arm pose, so "the arm has
# moved far from it" stands in for progress (docs/BENCHMARKS.md, "Off-expert states without an RL run"); with half
# the clips starting anywhere that reading fails on half the data, while the default starts the RL policy resets to
# stay covered. The added episodes all train; the first 24 keep their splits (validation, the test split) so
# best.pt is still chosen on default-start clips. Then HOLD-R and HOLD-C as `make train` trains one of each, the
# held-out eval, and the alignment check on the pink-noise benchmark's own buffers. Resumable.
#   nohup bash bench/start_mix.sh > /work/mix/log.txt 2>&1 &
# Variables: W (work folder, /work/mix), DATA (make demo's data: data), MODELS (hold_r,hold_c), THREADS, SEED (the
# training seed, 0) and RUN (the run folder, $W/run; a second seed trains into its own folder on the same clips).
# make's own variables reach it from the environment (e.g. PRECISION=fp32 to train as an fp32-only CPU does).
set -e
cd "$(dirname "$0")/.."
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1
VR=.venv/bin/vidreward
W=${W:-/work/mix}
DATA=${DATA:-data}
MODELS=${MODELS:-hold_r,hold_c}
THREADS=${THREADS:-}
SEED=${SEED:-0}
RUN=${RUN:-$W/run}
N=$(make -s print-EPISODES)
FLAGS="$(make -s print-TRAIN_RENDER_FLAGS | sed "s/--episodes $N/--episodes $((2 * N))/") --start-anywhere"
case " $FLAGS " in  # a Makefile whose flags no longer read "--episodes N" would render nothing new, silently
  *" --episodes $((2 * N)) "*) ;;
  *) echo "start_mix: no '--episodes $N' in make's TRAIN_RENDER_FLAGS to double: $FLAGS" >&2; exit 1;;
esac
mkdir -p "$W"
# 1. make demo's clips (their episode records, so render-demos skips them) plus N anywhere-start episodes per task.
if [ ! -f "$W/demos/done" ]; then
  [ -f "$DATA/demos/labels/train.json" ] || { echo "start_mix: run make shards first ($DATA/demos)" >&2; exit 1; }
  [ -d "$W/demos" ] || cp -r "$DATA/demos" "$W/demos"
  $VR render-demos --tasks "$(make -s print-DEMO_TASKS)" $FLAGS --output "$W/demos"
  # render-demos split the 2N episodes as one set; give the first N their make demo splits back, the rest to train
  .venv/bin/python - "$DATA/demos/labels" "$W/demos/labels" "$N" <<'EOF'
import json, sys
from pathlib import Path
orig, new, n = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
splits = ("train", "validation", "test")
entries = [e for s in splits for e in json.loads((new / f"{s}.json").read_text())]
home = {e["id"]: s for s in splits for e in json.loads((orig / f"{s}.json").read_text())}
out = {s: [] for s in splits}
for e in entries:
    if e["episode"] < n:
        out[home[e["id"]]].append(e)  # KeyError: an id make demo's data lacks
    else:
        out["train"].append(e)
for s in splits:
    (new / f"{s}.json").write_text(json.dumps(sorted(out[s], key=lambda e: e["id"]), indent=1))
    print(f"start_mix: {s}: {len(out[s])} clips")
EOF
  touch "$W/demos/done"
fi
# 2. Shards: make demo's committed clips are copied, only the new ones decoded.
if [ ! -f "$W/shards/done" ]; then
  [ -d "$W/shards" ] || cp -r "$DATA/shards" "$W/shards"
  $VR shards --source ssv2 --input "$W/demos" --output "$W/shards" --size 64 --workers 2
  touch "$W/shards/done"
fi
# 3. One model of each, with make train's per-model flags: budgets, future goals, crop scale (the ranking model's), pairing
#    (the discriminator's) and precision; no ensemble, no test-time views.
CROP=$(make -s print-MODEL_CROP_SCALE) PAIRING=$(make -s print-MODEL_PAIRING)
$VR train --shards "$W/shards" --output "$RUN" --models "$MODELS" --seed "$SEED" --steps "$(make -s print-TRAIN_STEPS)" \
  --model-steps "$(make -s print-MODEL_STEPS)" --future-goals "$(make -s print-FUTURE_GOALS)" \
  ${CROP:+--model-crop-scale $CROP} ${PAIRING:+--model-pairing $PAIRING} \
  --precision "$(make -s print-PRECISION)" ${THREADS:+--threads $THREADS} --resume
# 4. Held-out clips (make eval's first set) and the benchmark's buffers.
[ -f "$RUN/eval/metrics.json" ] || $VR eval --run "$RUN" --shards "$DATA/shards-eval" --split test --output "$RUN/eval"
B=bench/results/rl-work/rl-pink
if [ ! -d "$B/button-press-v3/hold_c/seed0" ]; then  # the buffers live only where `make bench-rl` ran (not committed)
  echo "start_mix: no benchmark buffers under $B; alignment check skipped (make bench-rl writes them)" >&2
elif [ ! -f "$RUN/alignment/alignment.md" ]; then .venv/bin/python bench/reward_alignment.py \
  $B/button-press-v3/hold_c/seed0 $B/button-press-v3/rank2reward/seed0 $B/coffee-button-v3/hold_c/seed0 \
  $B/door-close-v3/hold_c/seed0 --rewards "$MODELS,pixel" --reward-run "$RUN" --output "$RUN/alignment"
fi
echo "start_mix: done"
