# Shared by the issue-10 cell scripts (rotate_views.sh, fov_views.sh, budget_views.sh, hand_views.sh); sourced,
# never run. VR must be set.

# need_shards DIR...: stop with one line unless every DIR holds a shard manifest.
need_shards() {
  local f
  for f in "$@"; do
    [ -f "$f/manifest.parquet" ] || { echo "no $f/manifest.parquet: run make shards first" >&2; exit 1; }
  done
}

# eval_once RUN SHARDS OUT: `vidreward eval` of RUN on the test split of SHARDS into OUT, unless OUT is done.
eval_once() {
  [ -f "$3/metrics.json" ] || $VR eval --run "$1" --shards "$2" --split test --output "$3"
}

# eval_cell RUN HELDOUT TRAIN_SHARDS: the three evals every cell reports, as runs/default has them: held-out
# clips (HELDOUT/shards-eval), held-out hand views (HELDOUT/shards-hand-eval), test episodes of TRAIN_SHARDS.
eval_cell() {
  eval_once "$1" "$2/shards-eval" "$1/eval"
  eval_once "$1" "$2/shards-hand-eval" "$1/eval-hand"
  eval_once "$1" "$3" "$1/eval-test"
}
