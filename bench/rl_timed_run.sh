# Sourced by bench/rl_speed.sh and bench/rl_deferred.sh: `run NAME ARGS...` runs one short drawer-open
# `vidreward rl` (3,000 steps, 1,000 random, 2 evaluation episodes at the end, make train's models) into $out/NAME
# with ARGS added, and prints "NAME <step>,<steps/s>,<reward share of step time>" from its train.csv.
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1
run() {
  name=$1; shift; rm -rf "$out/$name"
  .venv/bin/vidreward rl --task drawer-open-v3 --steps 3000 --seed-steps 1000 --eval-every 3000 --eval-episodes 2 \
    --log-every 1000 --reward-run runs/default --output "$out/$name" "$@" > "$out/$name.log" 2>&1
  echo "$name $(tail -1 "$out/$name/train.csv" | cut -d, -f1-3)"
}
