#!/bin/bash
# RL on a task whose own video the reward models trained on (the papers' protocol: HOLD and Rank2Reward learn from
# video of the task they reward). `make demo`'s training data plus 24 episodes of TASK rendered with the same flags
# (same seed, views, appearance, demonstrator timing), reward models trained as `make train` trains them, the drift
# check, then bench_rl.py on TASK with the same settings and expert shards as the committed cells, so the
# `sparse` and `oracle` runs of docs/results/rl are the comparison. Resumable; long (about 15 min per RL run).
#   nohup bash bench/intask_rl.sh > /work/intask/log.txt 2>&1 &
# Variables: TASK (faucet-close-v3), W (work folder, /work/intask), DATA (make demo's data: data), MODELS
# (hold_r), REWARDS (hold_r), SEEDS (0,1,2), RESULTS (rl-intask, under docs/results),
# DRIFT_REWARDS (hold_r,pixel), EXTRA (more render-demos flags, below), NO_RL (stop after the drift check),
# THREADS (train --threads; 1 beside RL runs), N_STEP (bench_rl --n-step; unset: vidreward rl's 1-step returns).
# A TASK outside make demo's trained and held-out tasks (e.g. door-lock-v3) gets its own held-out expert clips (seed
# 1, un-jittered corner and corner3: make shards' HOLDOUT_RENDER_FLAGS, read from the Makefile; the corner clips are
# the goal image and D's positives) and its own drift/park states, both in W. (The committed door-lock evidence
# rendered corner only; its corner clips decode to the same frames as these: one simulation feeds every camera.)
set -e
cd "$(dirname "$0")/.."
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1
VR=.venv/bin/vidreward
TASK=${TASK:-faucet-close-v3}
W=${W:-/work/intask}
DATA=${DATA:-data}
MODELS=${MODELS:-hold_r}
REWARDS=${REWARDS:-hold_r}
SEEDS=${SEEDS:-0,1,2}
RESULTS=${RESULTS:-rl-intask}
DRIFT_REWARDS=${DRIFT_REWARDS:-hold_r,pixel}
EXTRA=${EXTRA:-}
NO_RL=${NO_RL:-}
THREADS=${THREADS:-}
N_STEP=${N_STEP:-}
DEMO_TASKS=$(make -s print-DEMO_TASKS)  # make demo's tasks and training-render flags, from the Makefile itself
FLAGS="$(make -s print-TRAIN_RENDER_FLAGS) $EXTRA"
mkdir -p "$W"
EXPERT="$DATA/shards,$DATA/shards-eval"
PERTURBED="$DATA"
case ",$DEMO_TASKS,$(make -s print-HOLDOUT_TASKS)," in
  *",$TASK,"*) ;;
  *)  # 0. held-out expert clips and off-expert states of a task make shards does not render
    [ -f "$W/expert-demos/labels/test.json" ] || $VR render-demos --tasks "$TASK" $(make -s print-HOLDOUT_RENDER_FLAGS) \
      --output "$W/expert-demos"
    [ -f "$W/expert-shards/manifest.parquet" ] || $VR shards --source ssv2 --input "$W/expert-demos" \
      --output "$W/expert-shards" --size 64 --workers 2
    EXPERT="$EXPERT,$W/expert-shards"
    PERTURBED="$W"
    for n in drift park; do
      [ -f "$W/perturbed-$n/done" ] || { .venv/bin/python bench/perturbed_rollouts.py --tasks "$TASK" --noise $n \
        --episodes 16 --expert-shards "$EXPERT" --output "$W/perturbed-$n" && touch "$W/perturbed-$n/done"; }
    done;;
esac
# 1. make demo's training clips plus the task's own (render-demos merges into an existing folder's labels). With
# EXTRA (render-demos flags, e.g. --start-anywhere) every task is rendered here with them instead of copied.
if [ ! -f "$W/demos/done-$TASK" ]; then
  rm -rf "$W/demos"
  if [ -z "$EXTRA" ]; then
    [ -f "$DATA/demos/labels/train.json" ] || { echo "intask_rl: run make shards first ($DATA/demos)" >&2; exit 1; }
    cp -r "$DATA/demos" "$W/demos"
    $VR render-demos --tasks "$TASK" $FLAGS --output "$W/demos"
  else
    $VR render-demos --tasks "$DEMO_TASKS,$TASK" $FLAGS --output "$W/demos"
  fi
  touch "$W/demos/done-$TASK"
fi
[ -f "$W/shards/manifest.parquet" ] || $VR shards --source ssv2 --input "$W/demos" --output "$W/shards" --size 64 --workers 2
# 2. Reward models, with make train's budgets and precision.
MODEL_STEPS=$(make -s print-MODEL_STEPS)
$VR train --shards "$W/shards" --output "$W/run" --models "$MODELS" --steps "$(make -s print-TRAIN_STEPS)" \
  ${MODEL_STEPS:+--model-steps $MODEL_STEPS} --precision "$(make -s print-PRECISION)" ${THREADS:+--threads $THREADS} --resume
# 3. Off-expert alignment on the task (make drift-check's states), before spending RL time.
[ -f "$W/run/drift-check/alignment.md" ] || .venv/bin/python bench/reward_alignment.py \
  "$PERTURBED/perturbed-drift/$TASK" "$PERTURBED/perturbed-park/$TASK" --rewards "$DRIFT_REWARDS" --reward-run "$W/run" --output "$W/run/drift-check"
[ -z "$NO_RL" ] || { echo "intask_rl: NO_RL set, stopping after the drift check: $W/run/drift-check/alignment.md"; exit 0; }
# 4. RL: the committed cells' settings, goal image and D positives from the same un-jittered expert clips.
.venv/bin/python bench/bench_rl.py rewards --tasks "$TASK" --all-tasks "$TASK" --rewards "$REWARDS" --seeds "$SEEDS" \
  --results "$RESULTS" --reward-run "$W/run" --expert-shards "$EXPERT" ${N_STEP:+--n-step $N_STEP}
