# vidreward: `make demo` runs the whole pipeline on the embedded Meta-World demo data; `make test` runs the tests.
# Every target names its outputs, so rerunning skips finished work.
SHELL := /bin/bash
PY := .venv/bin/python
VR := .venv/bin/vidreward
export HF_HUB_OFFLINE := 1
export MUJOCO_GL ?= egl
WORKERS ?= 2
DATA ?= data
RUN ?= runs/default
DEMO_TASKS ?= reach-v3,push-v3,drawer-open-v3,drawer-close-v3,door-open-v3,button-press-v3,button-press-topdown-v3
HOLDOUT_TASKS ?= window-open-v3,faucet-close-v3
EPISODES ?= 24
TRAIN_STEPS ?= 3000
# The ranking model and HOLD-R need the longer budget (docs/BENCHMARKS.md, "Hand-carried views" and "HOLD-R at
# 6,000 steps"); the discriminator and HOLD-C keep --steps (not measured at 6,000 on this data).
MODEL_STEPS ?= ranking=6000,hold_r=6000
# Seed ensembles (`train --ensemble`): hold_r=3 also trains HOLD-R with seeds 1 and 2 and serves the mean of the three
# as RUN/hold_r-ens, which orders frames from cameras never trained on better than any one seed (docs/BENCHMARKS.md,
# "Seed ensembles"; about 13-15 min more training); ENSEMBLE= trains one model each.
# discriminator=3: the early-fused discriminator's seeds differ widely on same-task goals (0.82 / 0.65 / 0.77); the
# mean of three is 0.80-0.90 on every held-out set, and RUN/rank2reward's Eq. 5 reads it (docs/BENCHMARKS.md, "The
# discriminator with early fusion"; about 13 min more training).
ENSEMBLE ?= hold_r=3,discriminator=3
# The ranking model trains without the augmentation's zoom (`train --model-crop-scale`; shift and colour jitter kept): a
# per-frame zoom and its shift move a frame by more than the arm moves between most frame pairs of a clip, so the
# Bradley-Terry labels are noise under it. The other models keep the zoom (HOLD-R without it: corner2 up, gripperPOV
# down on all three seeds; HOLD-C: worse) (docs/BENCHMARKS.md, "The ranking model without the zoom").
# MODEL_CROP_SCALE= trains every model with the zoom.
MODEL_CROP_SCALE ?= ranking=1
# HOLD-R trains on future goals half the time (`train --future-goals`, HOLD Eq. 2): a group's clip is cut after a frame
# drawn in proportion to its index and that frame is the goal, so the distance learns goals that are not a clip's last
# frame. Two draws of three seeds: corner2 up on all six (make train's mean 0.85, was 0.62; pixel 0.72), the test split
# 0.03 down (docs/BENCHMARKS.md, "Future goals"). The ranking model's two seeds moved both ways: not given.
# FUTURE_GOALS= for none.
FUTURE_GOALS ?= hold_r=0.5
# The discriminator sees the frame and its goal as one 6-channel image (`train --model-pairing`, early fusion), so it
# compares them pixel by pixel: two seeds tell the goal's episode from another episode of the same task better than
# concat's two on every held-out set (new episodes 0.82 / 0.65 against 0.59 / 0.55, pixel 0.64), and Rank2Reward's
# Eq. 5 over it orders gripperPOV at 0.81 / 0.81 (0.74 / 0.73) (docs/BENCHMARKS.md, "The discriminator with early
# fusion"); about 2.5 min more training. The other models keep concat (early fusion loses goals from other cameras).
MODEL_PAIRING ?= discriminator=early
# Test-time augmentation (`train --tta`): RUN/hold_r-ens-tta serves the HOLD-R mean averaged over the input and 7 fixed
# views drawn from HOLD-R's training zoom and shift, frames and goal through the same view. Every HOLD-R seed gained on
# the cameras it never saw (docs/BENCHMARKS.md, "Test-time augmentation"); it costs 8x the scoring, so RL keeps
# reading one HOLD-R unless told `--reward-model hold_r-ens-tta`. TTA= for none.
TTA ?= hold_r=8
TRAIN_FLAGS ?=
# The encoder's training forward in bfloat16 where the CPU (avx512_bf16, amx_bf16) or GPU computes it natively, else
# fp32; held-out quality within fp32's run-to-run spread (docs/BENCHMARKS.md, "bfloat16 training"). fp32 to turn off.
PRECISION ?= auto
# Free disk (GB) a first `make setup` asks for: .venv takes about 9 GB (torch's PyPI wheels bring CUDA libraries).
SETUP_FREE_GB ?= 10
APT_PACKAGES := ffmpeg libegl1 libegl-mesa0 libgl1 libosmesa6
comma := ,
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: setup demo demo-quick shards train eval rl test bench bench-rl drift-check lint clean

.venv/.deps-stamp: pyproject.toml
	@if ! dpkg -s $(APT_PACKAGES) >/dev/null 2>&1; then \
		echo "installing Debian packages: $(APT_PACKAGES)"; \
		$(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $(APT_PACKAGES); fi
	@test -x .venv/bin/python || python3.11 -m venv .venv || python3 -m venv .venv
	@need=$$(ls -d .venv/lib/python3*/site-packages/torch >/dev/null 2>&1 && echo 2 || echo $(SETUP_FREE_GB)); \
		case "$$need" in ''|*[!0-9]*) echo "make setup: SETUP_FREE_GB must be a whole number of GB, got '$$need'" >&2; \
		exit 1;; esac; \
		free=$$(df -Pk . | awk 'NR==2 {print int($$4 / 1048576)}'); \
		if [ "$$free" -lt "$$need" ]; then \
		echo "make setup: needs about $$need GB free on the disk of $$(pwd) for .venv (torch's CUDA wheels), $$free GB free" >&2; \
		exit 1; fi
	.venv/bin/pip install -q -U pip
	.venv/bin/pip install -q -e '.[dev]'
	@touch $@

setup: .venv/.deps-stamp

# --- data: Meta-World expert clips in the SSv2 layout, then 10 fps frame shards ---------------------
# Slower, varied demonstrators (clips of about 1-6 s at 10 fps), two jittered named cameras, two random views and
# one hand-carried camera per episode rendered from one simulation, appearance randomised; 12 pose groups, each
# shared by 2 episodes of every task (pose-matched negatives). corner2 and gripperPOV are never trained on.
TIME_FLAGS := --fps 10 --speed-range 0.2,0.5 --pause-prob 0.03
TASKS_PER_POSE ?= 0
TRAIN_RENDER_FLAGS = --episodes $(EPISODES) --seed 0 --cameras corner,corner3 --views 2 --hand-views 1 --appearance \
	--camera-jitter 10 --poses-per-camera 12 --episodes-per-pose 2 --tasks-per-pose $(TASKS_PER_POSE) $(TIME_FLAGS) --size 128 \
	--val-fraction 0.1 --test-fraction 0.2 --workers $(WORKERS)
$(DATA)/demos/labels/train.json: | setup
	$(VR) render-demos --tasks $(DEMO_TASKS) $(TRAIN_RENDER_FLAGS) --output $(DATA)/demos

# Held-out clips never trained on nor selected on (all in test.json): new episodes from the canonical corner
# view, unseen cameras (corner2, egocentric gripperPOV) and unseen tasks, default appearance. No jitter here: a
# counterfactual goal then differs from the true one by the scene only, never by the viewpoint.
HOLDOUT_RENDER_FLAGS = --episodes 4 --seed 1 --cameras corner,corner3 $(TIME_FLAGS) --val-fraction 0 --test-fraction 1 \
	--size 128 --workers $(WORKERS)
$(DATA)/demos-eval/labels/test.json: | setup
	$(VR) render-demos --tasks $(DEMO_TASKS) --episodes 3 --seed 1 --cameras corner,corner2,gripperPOV $(TIME_FLAGS) \
		--val-fraction 0 --test-fraction 1 --size 128 --workers $(WORKERS) --output $(DATA)/demos-eval
	$(VR) render-demos --tasks $(HOLDOUT_TASKS) $(HOLDOUT_RENDER_FLAGS) --output $(DATA)/demos-eval

# Held-out hand-carried views: the trained tasks' held-out episodes (seed 1) from `corner` and one fresh hand pose
# each (hand poses never trained on).
$(DATA)/demos-hand-eval/labels/test.json: | setup
	$(VR) render-demos --tasks $(DEMO_TASKS) --episodes 3 --seed 1 --cameras corner --hand-views 1 $(TIME_FLAGS) \
		--val-fraction 0 --test-fraction 1 --size 128 --workers $(WORKERS) --output $(DATA)/demos-hand-eval

$(DATA)/shards/manifest.parquet: $(DATA)/demos/labels/train.json
	$(VR) shards --source ssv2 --input $(DATA)/demos --output $(DATA)/shards --size 64 --workers $(WORKERS)

$(DATA)/shards-eval/manifest.parquet: $(DATA)/demos-eval/labels/test.json
	$(VR) shards --source ssv2 --input $(DATA)/demos-eval --output $(DATA)/shards-eval --size 64 --workers $(WORKERS)

$(DATA)/shards-hand-eval/manifest.parquet: $(DATA)/demos-hand-eval/labels/test.json
	$(VR) shards --source ssv2 --input $(DATA)/demos-hand-eval --output $(DATA)/shards-hand-eval --size 64 --workers $(WORKERS)

shards: $(DATA)/shards/manifest.parquet $(DATA)/shards-eval/manifest.parquet $(DATA)/shards-hand-eval/manifest.parquet

# --- reward models -------------------------------------------------------------------------------
$(RUN)/done: $(DATA)/shards/manifest.parquet
	$(VR) train --shards $(DATA)/shards --output $(RUN) --steps $(TRAIN_STEPS) $(if $(MODEL_STEPS),--model-steps $(MODEL_STEPS)) \
		$(if $(ENSEMBLE),--ensemble $(ENSEMBLE)) $(if $(MODEL_CROP_SCALE),--model-crop-scale $(MODEL_CROP_SCALE)) \
		$(if $(FUTURE_GOALS),--future-goals $(FUTURE_GOALS)) \
		$(if $(MODEL_PAIRING),--model-pairing $(MODEL_PAIRING)) $(if $(TTA),--tta $(TTA)) --precision $(PRECISION) \
		$(TRAIN_FLAGS) --resume
	@touch $@

train: $(RUN)/done

# --- evaluation: never on the validation clips best.pt was selected on ---------------------------------
# Held-out clips never trained on (new episodes, unseen cameras, unseen tasks), with breakdowns.
$(RUN)/eval/metrics.json: $(RUN)/done $(DATA)/shards-eval/manifest.parquet
	$(VR) eval --run $(RUN) --shards $(DATA)/shards-eval --split test --output $(RUN)/eval

# The test episodes of the training shards (trained tasks, jittered views like the training clips).
$(RUN)/eval-test/metrics.json: $(RUN)/done
	$(VR) eval --run $(RUN) --shards $(DATA)/shards --split test --output $(RUN)/eval-test

# The held-out hand-carried views.
$(RUN)/eval-hand/metrics.json: $(RUN)/done $(DATA)/shards-hand-eval/manifest.parquet
	$(VR) eval --run $(RUN) --shards $(DATA)/shards-hand-eval --split test --output $(RUN)/eval-hand

eval: $(RUN)/eval/metrics.json $(RUN)/eval-test/metrics.json $(RUN)/eval-hand/metrics.json

demo: shards train eval
	@echo "report:          $(RUN)/eval/report.md"
	@echo "reward curves:   rerun $(RUN)/eval/reward_curves.rrd"
	@echo "hand views:      $(RUN)/eval-hand/report.md, test split: $(RUN)/eval-test/report.md"

# `make demo-quick`: the same data, flags and three evaluations with each model trained once (no seed ensembles;
# ranking and HOLD-R at TRAIN_STEPS instead of MODEL_STEPS) into its own run folder, so it never stands in for
# runs/default's models. About half the wall time of `make demo`, weaker models: docs/BENCHMARKS.md, "Wall time".
DEMO_RUN ?= runs/demo
DEMO_OVERRIDES ?= MODEL_STEPS= ENSEMBLE=
demo-quick:
	@$(MAKE) --no-print-directory demo RUN=$(DEMO_RUN) $(DEMO_OVERRIDES)

# A short default RL run: the frozen Rank2Reward reward (Eq. 5, online D) driving SAC on drawer-open-v3.
$(RUN)/rl/drawer-open-rank2reward/summary.json: $(RUN)/done $(DATA)/shards-eval/manifest.parquet
	$(VR) rl --task drawer-open-v3 --reward rank2reward --reward-run $(RUN) \
		--expert-shards $(DATA)/shards,$(DATA)/shards-eval --steps 3000 --output $(RUN)/rl/drawer-open-rank2reward --resume

rl: $(RUN)/rl/drawer-open-rank2reward/summary.json

test: setup
	.venv/bin/python -m pytest tests -x -p no:cacheprovider; rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests selected"; exit 0; fi; exit $$rc

# Benchmarks (not tests); bench_rl.py is long: run it in the background, it resumes where it stopped.
bench: setup $(RUN)/done
	$(PY) bench/bench_shards.py
	$(PY) bench/bench_train.py --shards $(DATA)/shards --run $(RUN)
	$(PY) bench/bench_eval.py

# The RL benchmark (long: hours on 2 cores; resumable, run it in the background, results under
# docs/results/$(BENCH_RL_RESULTS)). First the agent check (our SAC beside stable-baselines3's, dense reward), then the
# rewards. Calibrated tasks: with pink exploration noise (`--noise-beta 1`) `sparse` alone learns these three partly
# in 30k steps on every seed run (final 0.1-0.6, 0.1-1.0, 0.1-1.0), where with SAC's white noise (seed 0) it never
# succeeds on any of them; with pink noise drawer-close is too easy (100 % by 10.2k steps on all three seeds) (docs/BENCHMARKS.md,
# "Pink exploration noise"). Tasks need expert clips (goal image, D's positives): button-press is a trained task;
# coffee-button and door-close, never trained on, get held-out clips rendered like make shards' held-out tasks.
# BENCH_RL_NOISE=0 BENCH_RL_RESULTS=rl BENCH_RL_TASKS=drawer-close-v3,button-press-topdown-v3,faucet-close-v3 is
# the earlier white-noise benchmark (docs/results/rl, reward models of 2026-12-16); bench_rl.py refuses to mix agents
# in one folder.
BENCH_RL_TASKS ?= button-press-v3,coffee-button-v3,door-close-v3
BENCH_RL_NOISE ?= 1
BENCH_RL_RESULTS ?= rl-pink
BENCH_RL_STEPS ?= 30000
BENCH_RL_RUN ?= $(RUN)
BENCH_RL_DATA ?= $(DATA)
space := $(subst ,, )
# The benchmark tasks make shards renders no clips of: held-out expert clips of them (seed 1, un-jittered corner and
# corner3), in $(BENCH_RL_DATA)/shards-bench.
BENCH_RL_CLIP_TASKS = $(filter-out $(subst $(comma),$(space),$(DEMO_TASKS) $(HOLDOUT_TASKS)),$(subst $(comma),$(space),$(BENCH_RL_TASKS)))
$(BENCH_RL_DATA)/shards-bench/manifest.parquet: | setup
	$(VR) render-demos --tasks $(subst $(space),$(comma),$(BENCH_RL_CLIP_TASKS)) $(HOLDOUT_RENDER_FLAGS) \
		--output $(BENCH_RL_DATA)/demos-bench
	$(VR) shards --source ssv2 --input $(BENCH_RL_DATA)/demos-bench --output $(BENCH_RL_DATA)/shards-bench --size 64 \
		--workers $(WORKERS)
BENCH_RL_EXPERT = $(BENCH_RL_DATA)/shards,$(BENCH_RL_DATA)/shards-eval$(if $(BENCH_RL_CLIP_TASKS),$(comma)$(BENCH_RL_DATA)/shards-bench)
bench-rl: setup $(BENCH_RL_RUN)/done $(BENCH_RL_DATA)/shards-eval/manifest.parquet \
		$(if $(BENCH_RL_CLIP_TASKS),$(BENCH_RL_DATA)/shards-bench/manifest.parquet)
	$(PY) bench/bench_rl.py agent --tasks $(BENCH_RL_TASKS) --all-tasks $(BENCH_RL_TASKS) --steps $(BENCH_RL_STEPS) \
		--seeds 0,1,2 --noise-beta $(BENCH_RL_NOISE) --results $(BENCH_RL_RESULTS)-agent
	$(PY) bench/bench_rl.py rewards --tasks $(BENCH_RL_TASKS) --all-tasks $(BENCH_RL_TASKS) --steps $(BENCH_RL_STEPS) \
		--seeds 0,1,2 --noise-beta $(BENCH_RL_NOISE) --results $(BENCH_RL_RESULTS) --reward-run $(BENCH_RL_RUN) \
		--expert-shards $(BENCH_RL_EXPERT)

# Before RL: the frozen rewards of $(RUN) on off-expert states (an untrained actor's drift to the workspace edge, and
# the hand parked at random points of the workspace with the task undone), Spearman with the dense reward and with the
# hand's displacement from its start; about 3 min per task, Meta-World only.
DRIFT_TASKS ?= drawer-close-v3,faucet-close-v3
OFF_EXPERT = drift park
$(DATA)/perturbed-%/done: $(DATA)/shards/manifest.parquet $(DATA)/shards-eval/manifest.parquet
	$(PY) bench/perturbed_rollouts.py --tasks $(DRIFT_TASKS) --noise $* --episodes 16 \
		--expert-shards $(DATA)/shards,$(DATA)/shards-eval --output $(DATA)/perturbed-$*
	@touch $@

drift-check: $(RUN)/done $(foreach n,$(OFF_EXPERT),$(DATA)/perturbed-$(n)/done)
	$(PY) bench/reward_alignment.py $(foreach n,$(OFF_EXPERT),$(foreach t,$(subst $(comma), ,$(DRIFT_TASKS)),$(DATA)/perturbed-$(n)/$(t))) \
		--reward-run $(RUN) --output $(RUN)/drift-check
	@echo "drift check:     $(RUN)/drift-check/alignment.md"

# A variable's value, for scripts that must render or train exactly as `make demo` does (bench/intask_rl.sh).
print-%:
	@echo $($*)

lint: setup
	.venv/bin/ruff check vidreward tests bench
	.venv/bin/ruff format --check vidreward tests bench

clean:
	rm -rf $(DATA) runs
