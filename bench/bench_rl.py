"""The RL benchmark: does a video reward make SAC learn faster than the sparse success reward?

Long and resumable: every run writes its evaluations as it goes, a finished run is skipped, an interrupted one
continues from its checkpoint; run it in the background over several sittings (``make bench-rl``)::

    nohup .venv/bin/python bench/bench_rl.py rewards --tasks drawer-close-v3,button-press-topdown-v3,faucet-close-v3 \
        --rewards sparse,pixel,hold_r,hold_c,rank2reward,gail,oracle --seeds 0,1,2 --steps 30000 --commit &

Suites:

- ``rewards``: ``vidreward rl`` (SAC from state) per task x reward x seed; the distances (``hold_r``, ``hold_c``,
  ``pixel``, ``random_encoder``) and the ``constant`` control add the sparse reward (HOLD's setting),
  ``rank2reward`` is Eq. 5 with the online discriminator.
- ``agent``: the agent check: ``vidreward rl --agent sac`` beside stable-baselines3's SAC (``bench/sb3_sac.py``)
  with the dense reward, same env, budget, envs and evaluation.
- ``summary``: only aggregate what is there (both suites).

Evidence, small and plain, committed (``--commit`` commits each finished run's files)::

    docs/results/rl/<task>/<reward>/seed<k>/eval.csv   step, success_rate, return_env, episodes
    docs/results/rl/<task>/<reward>/seed<k>/run.json   the exact command, versions, commit, wall time, steps/s
    docs/results/rl/summary.csv                        task, reward, n_seeds, budget, final success IQM, ci_lo,
                                                       ci_hi, steps_to_50, steps_to_80 (IQM curve), then
                                                       final_return_iqm, return_ci_lo, return_ci_hi (the last
                                                       evaluation's env return; per task, empty in ``all`` rows),
                                                       with ``--reference-results`` a ``source`` column
    docs/results/rl/summary.md, curves.png             the table and the per-task IQM curves with 95 % bands
    docs/results/rl/curves-vs-sparse.png               each reward against sparse, one panel per reward and task
    docs/results/rl/curves.csv                         task, reward, step, runs, success_iqm, band_lo, band_hi

(``docs/results/rl-agent/`` for the agent suite.) Aggregation: the interquartile mean over runs
(``rliable.metrics.aggregate_iqm``) with a 95 % stratified bootstrap interval (runs resampled with replacement
within each task, as ``rliable.library.StratifiedBootstrap``; that class is not used because its ``arch``
dependency does not import with pandas 3). Run folders (checkpoints, replay) live in ``bench/results/rl-work``.
"""

from __future__ import annotations

import argparse
import csv
import functools
import importlib.util
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DOCS = REPO / "docs" / "results"
WORK = HERE / "results" / "rl-work"
BENCH_TASKS = "drawer-close-v3,button-press-topdown-v3,faucet-close-v3"


def versions() -> dict:
    import importlib.metadata as md

    out = {}
    for pkg in ("vidreward", "torch", "mujoco", "metaworld", "gymnasium", "stable-baselines3", "rliable", "numpy"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = None
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "vidreward", "bench"], cwd=REPO, capture_output=True,
                           text=True).stdout.strip()  # fmt: skip
    out["commit"] = commit + ("+dirty" if dirty else "")
    out["machine"] = machine()
    return out


def machine() -> dict:
    """The CPU a run computed on: SAC turns last-digit float differences between CPUs into different runs, so two
    runs of one commit and seed agree only on the same kind of machine (docs/BENCHMARKS.md, "The 6,000-step HOLD-R
    in RL")."""
    import platform

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform()}


def read_eval(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with path.open() as f:
        return [{k: float(v) for k, v in r.items() if k in ("step", "success_rate", "return_env", "episodes")}
                for r in csv.DictReader(f)]  # fmt: skip


def finished(evidence: Path, steps: int) -> bool:
    rows = read_eval(evidence / "eval.csv")
    return bool(rows) and rows[-1]["step"] >= steps and (evidence / "run.json").exists()


BENCH_REWARDS = (
    "sparse,pixel,hold_r,hold_c,rank2reward,rank2reward-hold0.5-gp10,rank2reward-hold0.5-gp10-sparse,gail,"
    "gail-hold0.5-gp10,gail-hold0.5-gp10-sparse,oracle"
)

# A reward column may name a variant of an online-D reward: ``NAME-holdH`` is ``NAME`` with ``--expert-hold H`` (a
# share H of D's positives from the expert clips' goal states), ``NAME-gpL`` with ``--disc-grad-penalty L``,
# ``NAME-sparse`` with ``--plus-sparse`` (the success reward added, HOLD's setting), in that order, e.g.
# ``gail-hold0.5-gp10-sparse``; its runs keep a folder of their own beside ``NAME``'s.
VARIANT = re.compile(r"^(rank2reward|gail|airl)(-hold[0-9]*\.?[0-9]+)?(-gp[0-9]*\.?[0-9]+)?(-sparse)?$")
VARIANT_FLAGS = (("-hold", "--expert-hold"), ("-gp", "--disc-grad-penalty"), ("-sparse", "--plus-sparse"))


def reward_variant(name: str) -> tuple[str, list[str]]:
    """The ``vidreward rl --reward`` of a reward column and the extra flags of its variant."""
    m = VARIANT.match(name)
    if not m:
        return name, []
    flags = []
    for part, (prefix, flag) in zip(m.groups()[1:], VARIANT_FLAGS):
        if part:
            value = part.removeprefix(prefix)
            flags += [flag, value] if value else [flag]
    return m.group(1), flags


def variant_parent(name: str) -> str:
    """What a variant is set beside in summary.md: a ``-sparse`` variant beside the same variant without the success
    reward, any other beside its plain reward."""
    if name.endswith("-sparse"):
        return name.removesuffix("-sparse")
    return reward_variant(name)[0]


def is_variant(name: str) -> bool:
    return reward_variant(name)[1] != []


def check_variant(name: str) -> None:
    """A reward column's name and a variant's values, or a ValueError (``vidreward rl``'s own checks, before any run
    starts)."""
    from vidreward.rl_finetune.discriminator import check_grad_penalty
    from vidreward.rl_finetune.expert import check_hold
    from vidreward.rl_finetune.rewards import REWARDS

    if reward_variant(name)[0] not in REWARDS:
        raise ValueError(
            f"not a vidreward rl reward ({', '.join(REWARDS)}) nor a variant of rank2reward, gail or airl "
            "(NAME[-holdH][-gpL][-sparse], in that order)"
        )
    m = VARIANT.match(name)
    if m and m.group(2):
        check_hold(float(m.group(2).removeprefix("-hold")))
    if m and m.group(3):
        check_grad_penalty(float(m.group(3).removeprefix("-gp")))


def ours_command(task: str, reward: str, seed: int, a, work: Path) -> list[str]:
    """``vidreward rl`` for one run; evaluations only count successes, so only the last one is rendered."""
    reward, variant = reward_variant(reward)
    cmd = [sys.executable, "-m", "vidreward", "rl", "--task", task, "--reward", reward, "--seed", str(seed),
           "--steps", str(a.steps), "--eval-every", str(a.eval_every), "--eval-episodes", str(a.eval_episodes),
           "--horizon", str(a.horizon), "--utd", str(a.utd), "--log-every", str(a.eval_every), "--output", str(work),
           "--no-eval-learned-return"]  # fmt: skip
    if a.n_step is not None:
        cmd += ["--n-step", str(a.n_step)]
    if a.critic_layer_norm:
        cmd.append("--critic-layer-norm")
    if a.init_temperature is not None:
        cmd += ["--init-temperature", str(a.init_temperature)]
    if a.noise_beta is not None:
        cmd += ["--noise-beta", str(a.noise_beta)]
    from vidreward.rl_finetune.rewards import DISTANCE_REWARDS, FRAME_FREE_REWARDS, MODEL_REWARDS

    if reward not in FRAME_FREE_REWARDS:  # a model, a goal or D's positives
        cmd += ["--reward-run", a.reward_run, "--expert-shards", a.expert_shards]
    if a.reward_model is not None and reward in MODEL_REWARDS:
        cmd += ["--reward-model", a.reward_model]
    if reward in (*DISTANCE_REWARDS, "constant"):  # HOLD's setting, and the offset control beside it
        cmd.append("--plus-sparse")
    return cmd + variant


# What our SAC learns under: evidence run under other values is another agent, so a benchmark folder refuses to
# count it as a finished cell. A flag a command leaves out has vidreward rl's default (RLConfig's).
LEARNER_FIELDS = ("horizon", "utd", "n_step", "init_temperature", "noise_beta", "critic_layer_norm")


# bench/sb3_sac.py's settings a benchmark varies; their defaults are read from its parser.
SB3_FIELDS = ("--horizon", "--noise-beta")


@functools.cache
def sb3_defaults() -> dict:
    """``SB3_FIELDS`` with bench/sb3_sac.py's argparse defaults (the script is loaded by path, not imported)."""
    spec = importlib.util.spec_from_file_location("sb3_sac", HERE / "sb3_sac.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    parser = mod.build_parser()
    return {flag: parser.get_default(flag.lstrip("-").replace("-", "_")) for flag in SB3_FIELDS}


def learner_defaults() -> dict:
    """``LEARNER_FIELDS`` by flag, with vidreward rl's defaults (RLConfig's)."""
    from vidreward.rl_finetune.loop import RLConfig

    return {"--" + n.replace("_", "-"): RLConfig.__dataclass_fields__[n].default for n in LEARNER_FIELDS}


def flag_settings(cmd: list[str] | str, defaults: dict) -> dict:
    """The flags of ``defaults`` as ``cmd`` (a command, or run.json's string of one) sets them: a switch is on
    when present, a value is read as a float; a flag left out keeps its default."""
    tokens = cmd.split() if isinstance(cmd, str) else list(cmd)
    out = {}
    for flag, default in defaults.items():
        if isinstance(default, bool):
            out[flag] = flag in tokens or default
        else:
            out[flag] = float(tokens[tokens.index(flag) + 1]) if flag in tokens else float(default)
    return out


def learner_settings(cmd: list[str] | str) -> dict:
    """``LEARNER_FIELDS`` as ``cmd`` (a ``vidreward rl`` command) sets them, by flag."""
    return flag_settings(cmd, learner_defaults())


def check_same_learner(evidence: Path, cmd: list[str]) -> None:
    """Refuse to count a finished cell in ``evidence`` that our SAC ran under other settings than ``cmd``'s."""
    recorded = json.loads((evidence / "run.json").read_text()).get("command", "")
    if "vidreward rl" in recorded and "vidreward" in cmd:
        refuse_other_learner(evidence, learner_settings(recorded), learner_settings(cmd))
    elif "sb3_sac.py" in recorded and any(c.endswith("sb3_sac.py") for c in cmd):
        defaults = sb3_defaults()
        refuse_other_learner(evidence, flag_settings(recorded, defaults), flag_settings(cmd, defaults))


def refuse_other_learner(where: Path, old: dict, new: dict) -> None:
    diff = [f"{k} {old[k]} -> {new[k]}" for k in old if old[k] != new[k]]
    if diff:
        raise SystemExit(
            f"bench_rl: {where} was run with other agent settings ({', '.join(diff)}); "
            "give --results a folder of its own"
        )


def oracle_work(root: str, suite: str, task: str, seed: int) -> Path:
    """The work folder of our SAC on the dense reward: both the agent suite's "vidreward" and the rewards suite's
    "oracle", so one run serves both. An agent suite's folder ``X-agent`` pairs with the rewards suite's ``X``
    (``rl-agent`` with ``rl``, ``rl-pink-agent`` with ``rl-pink``); the defaults keep their old folder."""
    base = root.removesuffix("-agent") if suite == "agent" else root
    return WORK / "oracle" / task / f"seed{seed}" if base == "rl" else WORK / base / task / "oracle" / f"seed{seed}"


def check_same_work(work: Path, cmd: list[str]) -> None:
    """Refuse to copy a finished run of ``work`` (e.g. run by the other suite) that ran under other agent
    settings than ``cmd``'s, as its config.yaml records them (a field it predates ran at its default)."""
    import yaml

    config = work / "config.yaml"
    if "vidreward" not in cmd or not config.exists():
        return
    cfg, defaults = yaml.safe_load(config.read_text()), learner_defaults()
    old = {}
    for name, (flag, default) in zip(LEARNER_FIELDS, defaults.items()):
        value = cfg.get(name, default)
        old[flag] = bool(value) if isinstance(default, bool) else float(value)
    refuse_other_learner(work, old, learner_settings(cmd))


def reward_models(cmd: list[str]) -> dict | None:
    """The frozen model a ``vidreward rl`` command reads: its folder and the first 12 hex digits of the SHA-256 of its
    ``best.pt``, so runs of two trainings of the same folder name are told apart (None: no trained model read)."""
    import hashlib

    if "--reward-run" not in cmd:
        return None
    from vidreward.rl_finetune.rewards import MODEL_REWARDS

    reward = cmd[cmd.index("--reward") + 1]
    if reward not in MODEL_REWARDS:
        return None
    folder = cmd[cmd.index("--reward-model") + 1] if "--reward-model" in cmd else MODEL_REWARDS[reward]
    path = REPO / cmd[cmd.index("--reward-run") + 1] / folder
    best = path / "best.pt"
    digest = hashlib.sha256(best.read_bytes()).hexdigest()[:12] if best.exists() else None
    return {"folder": str(path.relative_to(REPO)) if path.is_relative_to(REPO) else str(path), "best_pt_sha256": digest}


def lock_path(work: Path) -> Path:
    return work.parent / f"{work.name}.lock"


def claim(work: Path) -> int | None:
    """Take ``work``'s lock (``<work>.lock``, the holder's pid) for this process: None when taken, else the pid of
    the live process that holds it (another ``bench_rl.py`` on the same results folder, which resumes the run
    itself). A lock whose process is gone is taken over."""
    lock = lock_path(work)
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                pid = int(lock.read_text().strip() or 0)
            except (OSError, ValueError):
                pid = 0
            if pid and pid != os.getpid():
                try:
                    os.kill(pid, 0)
                    return pid
                except ProcessLookupError:
                    pass
                except PermissionError:  # alive, another user's
                    return pid
            lock.unlink(missing_ok=True)  # stale (or ours): take it over
            continue
        with os.fdopen(fd, "w") as f:
            f.write(str(os.getpid()))
        return None
    return None


def release(work: Path) -> None:
    lock = lock_path(work)
    try:
        if int(lock.read_text().strip() or 0) == os.getpid():
            lock.unlink()
    except (OSError, ValueError):
        pass


def run_one(cmd: list[str], work: Path, evidence: Path, label: str, a) -> None:
    """Run (or resume) one run in ``work``; copy its eval.csv into ``evidence`` with run.json."""
    # A run stopped before its first checkpoint leaves eval.csv alone: `--resume` then starts it afresh (without
    # it `vidreward rl` refuses a folder that holds a run).
    started = (work / "checkpoint.pt").exists() or (work / "eval.csv").exists()
    if started and "--resume" not in cmd and "vidreward" in cmd:
        cmd = [*cmd, "--resume"]
    t0, vers, models = time.time(), versions(), reward_models(cmd)  # the code and model the run starts with
    done = read_eval(work / "eval.csv")
    if (work / "summary.json").exists() and done and done[-1]["step"] >= a.steps:  # run by the other suite
        check_same_work(work, cmd)
        print(f"[{time.strftime('%H:%M:%S')}] {label}: finished in {work}, copying its evidence", flush=True)
    else:
        print(f"[{time.strftime('%H:%M:%S')}] {label}: {' '.join(cmd)}", flush=True)
        env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "HF_HUB_OFFLINE": "1"}
        with (work.parent / f"{work.name}.log").open("a") as log:
            subprocess.run(cmd, check=True, cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT)
    evidence.mkdir(parents=True, exist_ok=True)
    rows = read_eval(work / "eval.csv")
    with (evidence / "eval.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["step", "success_rate", "return_env", "episodes"])
        w.writeheader()
        for r in rows:
            w.writerow({"step": int(r["step"]), "success_rate": r["success_rate"], "return_env": round(r["return_env"], 3),
                        "episodes": int(r["episodes"])})  # fmt: skip
    sps = None
    train = work / "train.csv"
    if train.exists():
        with train.open() as f:
            tr = list(csv.DictReader(f))
        sps = float(tr[-1]["steps_per_s"]) if tr else None
    elif (work / "run.json").exists():
        sps = json.loads((work / "run.json").read_text()).get("steps_per_s")
    cmd_shown = [c.replace(str(REPO) + "/", "") for c in cmd]
    cmd_shown[0] = ".venv/bin/python" if cmd_shown[0] == sys.executable else cmd_shown[0]
    meta = {"command": " ".join(cmd_shown), "versions": vers, "wall_s_this_sitting": round(time.time() - t0, 1),
            "steps_per_s": sps, "date": time.strftime("%Y-%m-%d %H:%M:%S %Z")}  # fmt: skip
    if models is not None:
        meta["reward_model"] = models
    (evidence / "run.json").write_text(json.dumps(meta, indent=1) + "\n")
    if a.commit:
        commit([evidence], f"bench-rl: {label}")


def commit(paths: list[Path], message: str) -> None:
    rel = [str(p.relative_to(REPO)) for p in paths]
    for _ in range(5):  # another git command may hold the index lock for a moment
        add = subprocess.run(["git", "add", "--", *rel], cwd=REPO, capture_output=True)
        done = subprocess.run(["git", "commit", "-q", "-m", message, "--", *rel], cwd=REPO, capture_output=True)
        if add.returncode == 0 and done.returncode in (0, 1):
            return
        time.sleep(2)


# --- aggregation ------------------------------------------------------------------------------------------
def iqm(x: np.ndarray) -> float:
    from rliable import metrics

    return float(metrics.aggregate_iqm(np.asarray(x, float).reshape(-1, 1)))


def stratified_bootstrap_ci(per_task: list[np.ndarray], reps: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95 % percentile interval of the IQM over all runs of all tasks; ``per_task`` holds each task's run scores,
    and runs are resampled with replacement within each task (rliable's stratified bootstrap)."""
    from scipy.stats import trim_mean

    rng = np.random.default_rng(seed)
    # The draws in the order of one resample at a time; the IQM (rliable's: a 25 % trimmed mean) of all resamples
    # in one call, since a call per resample cost most of a summary's minutes.
    samples = np.stack([np.concatenate([x[rng.integers(0, len(x), len(x))] for x in per_task]) for _ in range(reps)])
    stats = trim_mean(samples.astype(float), 0.25, axis=1)
    return float(np.percentile(stats, 2.5)), float(np.percentile(stats, 97.5))


def collect(root: Path) -> dict[tuple[str, str], list[list[dict]]]:
    groups: dict[tuple[str, str], list[list[dict]]] = {}
    for ev in sorted(root.glob("*/*/seed*/eval.csv")):
        task, reward = ev.parts[-4], ev.parts[-3]
        rows = read_eval(ev)
        if rows:
            groups.setdefault((task, reward), []).append(rows)
    return groups


def first_step(steps: list[float], curve: np.ndarray, level: float) -> int | None:
    hit = np.flatnonzero(curve >= level - 1e-9)  # (1 + 0.4 + 1) / 3 is 0.7999... in floats
    return int(steps[hit[0]]) if len(hit) else None


def success_matrix(runs: list[list[dict]], steps: list[float], key: str = "success_rate") -> np.ndarray:
    """(runs, steps) success rates (or another eval.csv column, ``key``) at ``steps``."""
    return np.array([[next(r[key] for r in rows if r["step"] == s) for s in steps] for rows in runs])


def final_return(runs: list[list[dict]], steps: list[float]) -> dict:
    """IQM and 95 % bootstrap interval of the evaluation episodes' env return at the last shared step: where no
    reward succeeds, whether a reward moves the policy toward the task (Meta-World's dense reward) or away."""
    last = success_matrix(runs, steps[-1:], "return_env")[:, 0]
    lo, hi = stratified_bootstrap_ci([last])
    return {"final_return_iqm": round(iqm(last), 1), "return_ci_lo": round(lo, 1), "return_ci_hi": round(hi, 1)}


def curve_row(task: str, reward: str, per_task: list[np.ndarray], steps: list[float]) -> tuple[dict, tuple]:
    """The summary row and the IQM curve with its 95 % band of one reward on one task (or on all tasks together:
    ``per_task`` then holds one (runs, steps) matrix per task); the curve carries the runs per task."""
    curve = np.array([iqm(np.concatenate([m[:, j] for m in per_task])) for j in range(len(steps))])
    band = np.array([stratified_bootstrap_ci([m[:, j] for m in per_task], seed=j) for j in range(len(steps))])
    lo, hi = stratified_bootstrap_ci([m[:, -1] for m in per_task])
    runs = tuple(len(m) for m in per_task)
    row = {"task": task, "reward": reward, "n_seeds": sum(runs) if task != "all" else min(runs),
           "budget": int(steps[-1]), "final_success_iqm": round(curve[-1], 3), "ci_lo": round(lo, 3),
           "ci_hi": round(hi, 3), "steps_to_50": first_step(steps, curve, 0.5), "steps_to_80": first_step(steps, curve, 0.8)}  # fmt: skip
    return row, (steps, curve, band, runs)


def versus(curves: dict, rows: dict, task: str, reward: str, against: str) -> tuple[str, str, str]:
    """The issue's two tests of a reward against the reference (``sparse``; ``sb3`` in the agent suite) on one task:
    is its IQM curve above the reference's at every shared evaluation from the midpoint of the budget on, and do
    the final 95 % intervals not overlap (``above``/``below``/``overlap``)? Third: the step from which its 95 % band
    stays above the reference's (``bands_apart_from``; ``never``), where intervals are compared at all."""
    if reward == against or (task, against) not in curves:
        return "—", "—", "—"
    (s_a, c_a, _, k_a), (s_b, c_b, _, k_b) = curves[(task, reward)], curves[(task, against)]
    shared = sorted(set(s_a) & set(s_b))
    if not shared:  # the agent suite: evaluations at different steps (episode boundaries vs exact multiples)
        return "— (different eval steps)", "—", "—"
    if (
        task == "all" and k_a != k_b
    ):  # pooled over tasks, runs per task differ: the pooled IQMs weight the tasks differently
        return "— (unequal runs per task)", "—", "—"
    half = [x for x in shared if x >= shared[-1] / 2]
    above = all(c_a[s_a.index(x)] > c_b[s_b.index(x)] for x in half)
    a, b = rows[(task, reward)], rows[(task, against)]
    if min(sum(k_a), sum(k_b)) < 2:  # runs behind each interval (all: pooled)
        return ("yes" if above else "no"), "— (1 seed)", "—"
    apart = "above" if a["ci_lo"] > b["ci_hi"] else "below" if a["ci_hi"] < b["ci_lo"] else "overlap"
    since = bands_apart_from(curves, task, reward, against)
    return ("yes" if above else "no"), apart, ("never" if since is None else str(since))


def bands_apart_from(curves: dict, task: str, reward: str, against: str) -> int | None:
    """The first shared evaluation step from which ``reward``'s 95 % band lies above ``against``'s at every later
    evaluation to the end of the budget (None: not even at the last one)."""
    (s_a, _, b_a, _), (s_b, _, b_b, _) = curves[(task, reward)], curves[(task, against)]
    shared = sorted(set(s_a) & set(s_b))
    first = None
    for x in reversed(shared):
        if b_a[s_a.index(x), 0] <= b_b[s_b.index(x), 1]:
            break
        first = int(x)
    return first


def pair_table(curves: dict, rows: dict, tasks: list[str], reward: str, against: str) -> list[str]:
    """summary.md's lines comparing ``reward`` with ``against`` head to head (the issue's "rank2reward at least
    matches gail") on every task both ran: final IQMs, the mean IQM over the shared evaluations (the area under the
    curve), whether ``reward``'s final IQM is at least ``against``'s, and ``versus``'s two interval tests."""
    out = []
    for task in tasks:
        if (task, reward) not in curves or (task, against) not in curves:
            continue
        (s_a, c_a, _, _), (s_b, c_b, _, _) = curves[(task, reward)], curves[(task, against)]
        shared = sorted(set(s_a) & set(s_b))
        if not shared:
            continue
        auc_a = float(np.mean([c_a[s_a.index(x)] for x in shared]))
        auc_b = float(np.mean([c_b[s_b.index(x)] for x in shared]))
        a, b = rows[(task, reward)], rows[(task, against)]
        above, apart, _ = versus(curves, rows, task, reward, against)
        matches = "yes" if a["final_success_iqm"] >= b["final_success_iqm"] else "no"
        out.append(f"| {task} | {a['final_success_iqm']:.2f} [{a['ci_lo']:.2f}, {a['ci_hi']:.2f}] | "
                   f"{b['final_success_iqm']:.2f} [{b['ci_lo']:.2f}, {b['ci_hi']:.2f}] | {auc_a:.2f} / {auc_b:.2f} | "
                   f"{matches} | {above} | {apart} |")  # fmt: skip
    if not out:
        return []
    return ["", f"{reward} against {against} (the tasks both ran, the same budget; seeds as run, see the seeds column above):", "",
            f"| task | {reward} final IQM [95 % CI] | {against} final IQM [95 % CI] | mean IQM over the evaluations "
            f"({reward} / {against}) | {reward}'s final IQM at least {against}'s | IQM above {against}'s at every "
            f"evaluation from the midpoint | final 95 % CIs apart from {against}'s |",
            "|---|---|---|---|---|---|---|", *out]  # fmt: skip


def write_curves(curves: dict, path: Path) -> None:
    """Every IQM curve point with its 95 % band and runs: the numbers behind curves.png."""
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["task", "reward", "step", "runs", "success_iqm", "band_lo", "band_hi"])
        for (task, reward), (steps, curve, band, runs) in sorted(curves.items()):
            for j, step in enumerate(steps):
                w.writerow([task, reward, int(step), sum(runs), round(float(curve[j]), 3), round(float(band[j, 0]), 3),
                            round(float(band[j, 1]), 3)])  # fmt: skip


def with_reference(
    groups: dict, reference: Path, rewards: list[str] | None = None
) -> tuple[dict, list[tuple[str, str]]]:
    """``groups`` plus the (task, reward) cells of ``reference`` (another results folder) that ``groups`` lacks, for
    the tasks ``groups`` ran (and only ``rewards``, if given): e.g. a study of one reward model sets the main
    benchmark's sparse runs beside its own without copying their files. Returns the merged groups and the cells
    read from ``reference``."""
    tasks = {t for t, _ in groups}
    extra = {
        k: v
        for k, v in collect(reference).items()
        if k[0] in tasks and k not in groups and (rewards is None or k[1] in rewards)
    }
    return groups | extra, sorted(extra)


def source(reference: Path | None, cells: list[tuple[str, str]], borrowed: list[tuple[str, str]]) -> dict:
    """summary.csv's ``source`` column (only with a reference folder): the folder a row's runs were read from,
    empty for this folder's own, ``mixed`` for an ``all`` row that pools both."""
    if reference is None:
        return {}
    n = sum(c in borrowed for c in cells)
    return {"source": "" if n == 0 else reference.name if n == len(cells) else f"mixed ({reference.name})"}


def summarise(
    root: Path,
    budget: int | None = None,
    bench_tasks: list[str] | None = None,
    reference: Path | None = None,
    reference_rewards: list[str] | None = None,
) -> list[dict]:
    """summary.csv, summary.md and curves.png (the benchmark tasks and ``all``) of every run under ``root``; runs
    are cut at ``budget`` and only steps every seed of a (task, reward) has reached count. A reward run on every one of ``bench_tasks``
    (default: every task there) also gets an ``all`` row: the IQM over all its runs of those tasks (rliable's
    aggregate), at the steps they share; calibration-only tasks then stay out of it. With ``reference`` (another
    results folder), the cells of ``root``'s tasks that ``root`` lacks (of ``reference_rewards``, default every
    reward) are read from there, and the table says so
    (``source`` column of summary.csv, a line under summary.md's table)."""
    groups, borrowed = collect(root), []
    if reference is not None:
        groups, borrowed = with_reference(groups, reference, reference_rewards)
    out, curves, mats = [], {}, {}
    for (task, reward), runs in sorted(groups.items()):
        steps = sorted(set.intersection(*[{r["step"] for r in rows} for rows in runs]))
        if budget is not None:
            steps = [s for s in steps if s <= budget]
        mats[(task, reward)] = (steps, success_matrix(runs, steps))
        row, curves[(task, reward)] = curve_row(task, reward, [mats[(task, reward)][1]], steps)
        out.append(row | final_return(runs, steps) | source(reference, [(task, reward)], borrowed))
    tasks = sorted(bench_tasks or {t for t, _ in groups})
    for reward in sorted({r for _, r in groups}):
        if len(tasks) < 2 or any((t, reward) not in mats for t in tasks):
            continue
        steps = sorted(set.intersection(*[set(mats[(t, reward)][0]) for t in tasks]))
        if not steps:
            continue
        per_task = [mats[(t, reward)][1][:, [mats[(t, reward)][0].index(s) for s in steps]] for t in tasks]
        row, curves[("all", reward)] = curve_row("all", reward, per_task, steps)
        returns = dict.fromkeys(("final_return_iqm", "return_ci_lo", "return_ci_hi"))  # returns: per task only
        out.append(row | returns | source(reference, [(t, reward) for t in tasks], borrowed))
    if not out:
        return out
    with (root / "summary.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(out[0]))
        w.writeheader()
        w.writerows(out)
    agent_suite = root.name == "rl-agent" or root.name.endswith("-agent")  # e.g. rl-pink-agent
    against = "sb3" if agent_suite else "sparse"
    name = "agent" if agent_suite else "reward"
    lines = [f"| task | {name} | seeds | budget | final success IQM [95 % CI] | final env return IQM [95 % CI] | "
             f"steps to 50 % | steps to 80 % | "
             f"IQM above {against}'s at every evaluation from the midpoint | final 95 % CIs apart from {against}'s | "
             f"95 % bands above {against}'s from step to the end |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    by_key = {(r["task"], r["reward"]): r for r in out}
    header, rest = lines[:], []
    for r in out:
        s50, s80 = (r[k] if r[k] is not None else "> budget" for k in ("steps_to_50", "steps_to_80"))
        seeds = (
            r["n_seeds"]
            if r["task"] != "all"
            else f"≥ {r['n_seeds']} per task, {sum(curves[('all', r['reward'])][3])} runs"
        )
        above, apart, since = versus(curves, by_key, r["task"], r["reward"], against)
        ret = (
            "—"
            if r["final_return_iqm"] is None or np.isnan(r["final_return_iqm"])
            else (f"{r['final_return_iqm']:.0f} [{r['return_ci_lo']:.0f}, {r['return_ci_hi']:.0f}]")
        )
        line = (f"| {r['task']} | {r['reward']} | {seeds} | {r['budget']} | {r['final_success_iqm']:.2f} "
                f"[{r['ci_lo']:.2f}, {r['ci_hi']:.2f}] | {ret} | {s50} | {s80} | {above} | {apart} | {since} |")  # fmt: skip
        (lines if r["task"] in tasks or r["task"] == "all" else rest).append(line)
    if borrowed:
        cells = ", ".join(f"{t} {r}" for t, r in borrowed)
        lines += ["", f"Read from `docs/results/{reference.name}` (runs of that folder, not this one's): {cells}."]
    if rest:  # tasks outside the benchmark (calibration runs) in a table of their own
        lines += ["", "Other tasks (calibration; not in the `all` rows):", "", *header, *rest]
    lines += pair_table(curves, by_key, [*tasks, "all"], "rank2reward", "gail")
    for variant in sorted({r for _, r in groups if is_variant(r)}):  # each against its parent, and gail's
        base = reward_variant(variant)[0]
        lines += pair_table(curves, by_key, [*tasks, "all"], variant, variant_parent(variant))
        if base == "rank2reward":
            lines += pair_table(curves, by_key, [*tasks, "all"], variant, "gail" + variant.removeprefix(base))
    (root / "summary.md").write_text("\n".join(lines) + "\n")
    write_curves(curves, root / "curves.csv")
    # the benchmark tasks' curves; a folder that ran none of them (e.g. a study on one task) plots what it ran
    shown = {k: v for k, v in curves.items() if k[0] in tasks or k[0] == "all"} or curves
    plot(shown, root / "curves.png", against)
    verdicts = {k: versus(curves, by_key, *k, against)[1] for k in shown}
    plot_against(shown, verdicts, root / f"curves-vs-{against}.png", against)
    return out


def reward_colours(names: list[str], reference: str) -> dict:
    """One colour per reward, the same in every panel of a figure: tab10's ten strong colours first, then their light shades, the
    reference (``sparse``; ``sb3`` in the agent suite) black."""
    import matplotlib.pyplot as plt

    others = [r for r in names if r != reference]
    cmap = plt.get_cmap("tab20")  # its even entries are tab10's strong colours, the odd ones their light shades
    order = [*range(0, 20, 2), *range(1, 20, 2)]
    return {r: cmap(order[i % 20]) for i, r in enumerate(others)} | {reference: (0.0, 0.0, 0.0, 1.0)}


def plot(curves: dict, path: Path, reference: str = "sparse") -> None:
    """Every reward's IQM curve with its 95 % band, one panel per task (and ``all``); the reference dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted({t for t, _ in curves if t != "all"}) + (["all"] if any(t == "all" for t, _ in curves) else [])
    colour = reward_colours(sorted({r for _, r in curves}), reference)
    cols = min(3, len(tasks))
    rows = -(-len(tasks) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.4 * rows), squeeze=False)
    for (task, reward), (steps, curve, band, runs) in sorted(curves.items()):
        ax = axes.flat[tasks.index(task)]
        ref = reward == reference
        ax.plot(steps, curve, label=f"{reward} (n={sum(runs)})", color=colour[reward], ls="--" if ref else "-",
                lw=2 if ref else 1.3, zorder=3 if ref else 2)  # fmt: skip
        ax.fill_between(steps, band[:, 0], band[:, 1], color=colour[reward], alpha=0.12)
        ax.set_title("all tasks (IQM over every run)" if task == "all" else task)
        ax.set_xlabel("env steps")
        ax.set_ylabel("success rate (IQM over seeds)")
        ax.set_ylim(-0.03, 1.03)
    for i, ax in enumerate(axes.flat):
        if i < len(tasks):
            ax.legend(fontsize=6.5, loc="upper left", framealpha=0.8)
        else:
            ax.set_axis_off()
    fig.suptitle("SAC success rate, IQM over seeds with 95 % stratified bootstrap bands", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_against(curves: dict, verdicts: dict, path: Path, reference: str = "sparse") -> None:
    """The issue's comparison one pair at a time: a row per reward, a column per task (and ``all``), each panel
    that reward's IQM curve and 95 % band over the reference's (grey, dashed), titled with the final intervals'
    verdict (``verdicts[(task, reward)]``: above / below / overlap)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted({t for t, _ in curves if t != "all"}) + (["all"] if any(t == "all" for t, _ in curves) else [])
    rewards = sorted({r for _, r in curves if r != reference})
    if not rewards or not any((t, reference) in curves for t in tasks):
        return
    fig, axes = plt.subplots(len(rewards), len(tasks), figsize=(2.6 * len(tasks), 1.75 * len(rewards)),
                             squeeze=False, sharex=True, sharey=True)  # fmt: skip
    for i, reward in enumerate(rewards):
        for j, task in enumerate(tasks):
            ax = axes[i, j]
            if (task, reward) not in curves:
                ax.text(0.5, 0.5, "not run", ha="center", va="center", fontsize=7, color="0.5", transform=ax.transAxes)
            for name, ls, c in ((reference, "--", "0.35"), (reward, "-", "tab:blue")):
                if (task, name) not in curves:
                    continue
                steps, curve, band, runs = curves[(task, name)]
                ax.plot(steps, curve, ls=ls, color=c, lw=1.3)
                ax.fill_between(steps, band[:, 0], band[:, 1], color=c, alpha=0.18)
            head = ("all tasks" if task == "all" else task) + "\n" if i == 0 else ""
            if (task, reward) in curves:
                n = sum(curves[(task, reward)][3])
                ax.set_title(f"{head}n={n}, final: {verdicts.get((task, reward), '—')}", fontsize=6.5)
            elif head:
                ax.set_title(head, fontsize=6.5)
            ax.set_ylim(-0.03, 1.03)
            ax.tick_params(labelsize=6)
            if j == 0:
                ax.set_ylabel(reward, fontsize=6.5)
    fig.suptitle(f"each reward (blue) against {reference} (grey, dashed): success IQM over seeds, 95 % bands; "
                 f"x: env steps", fontsize=8)  # fmt: skip
    fig.tight_layout(rect=(0, 0, 1, 0.985))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("suite", choices=["rewards", "agent", "summary"])
    ap.add_argument("--tasks", default=BENCH_TASKS)
    ap.add_argument("--all-tasks", default=BENCH_TASKS,
                    help="the tasks the `all` rows aggregate (calibration-only tasks stay out)")  # fmt: skip
    ap.add_argument("--rewards", default=BENCH_REWARDS,
                    help="reward columns; NAME-holdH, NAME-gpL, NAME-holdH-gpL (rank2reward, gail, airl) run NAME "
                         "with --expert-hold H, --disc-grad-penalty L")  # fmt: skip
    ap.add_argument("--agents", default="vidreward,sb3", help="agent suite: which SACs")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--steps", type=int, default=30000)
    ap.add_argument("--eval-every", type=int, default=2500)
    ap.add_argument("--eval-episodes", type=int, default=10)
    ap.add_argument("--horizon", type=int, default=150)
    ap.add_argument("--utd", type=float, default=0.5)
    ap.add_argument("--n-step", type=int, default=None, help="our SAC's n-step returns (default: vidreward rl's, 1)")
    ap.add_argument("--critic-layer-norm", action="store_true", help="our SAC with LayerNorm critics")
    ap.add_argument(
        "--init-temperature",
        type=float,
        default=None,
        help="our SAC's initial entropy temperature (default: vidreward rl's, 0.1)",
    )
    ap.add_argument("--noise-beta", type=float, default=None,
                    help="our SAC's exploration noise 1/f^beta (default: vidreward rl's, 0 = white; 1 = pink)")  # fmt: skip
    ap.add_argument("--reward-run", default="runs/default")
    ap.add_argument("--expert-shards", default="data/shards,data/shards-eval")
    ap.add_argument("--reward-model", default=None,
                    help="the model folder of --reward-run the trained rewards read (e.g. hold_r-ens; give a --results "
                         "folder of its own, as the evidence keeps the reward's name)")  # fmt: skip
    ap.add_argument("--order", choices=["seed-major", "task-major"], default="seed-major",
                    help="seed-major: every task and reward gets seed 0 before any gets seed 1 (partial results stay balanced)")  # fmt: skip
    ap.add_argument("--commit", action="store_true", help="git-commit each finished run's evidence")
    ap.add_argument("--reference-results", default=None,
                    help="another folder under docs/results whose runs fill the cells (task, reward) of --results' "
                         "tasks that --results lacks, in its summary (e.g. the main benchmark's sparse runs beside a "
                         "study of one reward model); marked as read from there")  # fmt: skip
    ap.add_argument(
        "--reference-rewards",
        default=None,
        help="only these rewards' cells from --reference-results (comma-separated; default every one)",
    )
    ap.add_argument("--results", default=None,
                    help="evidence folder under docs/results (default rl, or rl-agent for the agent suite); a benchmark "
                         "with other settings (e.g. --horizon) needs its own, so that its runs never mix with these")  # fmt: skip
    a = ap.parse_args(argv)
    if a.noise_beta is not None:
        from vidreward.rl_finetune.sac import check_noise_beta

        try:
            check_noise_beta(a.noise_beta)
        except ValueError as e:
            ap.error(str(e))
    for name in a.rewards.split(",") if a.suite == "rewards" else []:
        try:
            check_variant(name)
        except ValueError as e:
            ap.error(f"--rewards {name}: {e}")
    seeds, tasks, all_tasks = [int(s) for s in a.seeds.split(",")], a.tasks.split(","), a.all_tasks.split(",")
    if a.suite == "agent":
        root = DOCS / (a.results or "rl-agent")
        names = a.agents.split(",")
    else:
        root = DOCS / (a.results or "rl")
        names = a.rewards.split(",")
    reference = DOCS / a.reference_results if a.reference_results else None
    if reference is not None and not reference.is_dir():
        ap.error(f"--reference-results {a.reference_results}: no folder {reference}")
    if a.reference_rewards and reference is None:
        ap.error("--reference-rewards needs --reference-results (the folder to read those rewards' runs from)")
    ref_rewards = a.reference_rewards.split(",") if a.reference_rewards else None
    jobs = [(s, t, n) for s in seeds for t in tasks for n in names]
    if a.order == "task-major":
        jobs.sort(key=lambda j: (j[1], j[2], j[0]))
    if a.suite != "summary":
        for seed, task, name in jobs:
            evidence = root / task / name / f"seed{seed}"
            shared = (a.suite == "agent" and name == "vidreward") or (a.suite == "rewards" and name == "oracle")
            work = (
                oracle_work(root.name, a.suite, task, seed)
                if shared
                else WORK / root.name / task / name / f"seed{seed}"
            )
            if a.suite == "agent" and name == "sb3":
                cmd = [sys.executable, str(HERE / "sb3_sac.py"), "--task", task, "--reward", "oracle", "--seed", str(seed),
                       "--steps", str(a.steps), "--eval-every", str(a.eval_every), "--eval-episodes", str(a.eval_episodes),
                       "--horizon", str(a.horizon), "--output", str(work)]  # fmt: skip
                if a.noise_beta is not None:
                    cmd += ["--noise-beta", str(a.noise_beta)]
            else:
                cmd = ours_command(task, "oracle" if a.suite == "agent" else name, seed, a, work)
            if finished(evidence, a.steps):
                check_same_learner(evidence, cmd)
                continue
            work.parent.mkdir(parents=True, exist_ok=True)
            label = f"{root.name} {task} {name} seed {seed}"
            holder = claim(work)
            if holder is not None:  # two lanes on one folder: the other one runs (or resumes) this cell
                print(
                    f"[{time.strftime('%H:%M:%S')}] {label}: run by pid {holder} ({lock_path(work)}), skipped",
                    flush=True,
                )
                continue
            if finished(evidence, a.steps):  # finished by the other lane between the two checks
                release(work)
                continue
            try:
                run_one(cmd, work, evidence, label, a)
            except subprocess.CalledProcessError as e:  # e.g. no expert clips of the task: say so, go on
                print(f"  failed (exit {e.returncode}); its log: {work.parent / (work.name + '.log')}", flush=True)
                continue
            finally:
                release(work)
            summarise(root, bench_tasks=all_tasks, reference=reference, reference_rewards=ref_rewards)
            if a.commit:
                commit(
                    [
                        root / "summary.csv",
                        root / "summary.md",
                        root / "curves.csv",
                        root / "curves.png",
                        *root.glob("curves-vs-*.png"),
                    ],
                    f"bench-rl: {root.name} summary",
                )
    summary_roots = [DOCS / a.results] if a.results else [DOCS / "rl-agent", DOCS / "rl"]
    for r in summary_roots if a.suite == "summary" else [root]:
        rows = summarise(r, bench_tasks=all_tasks, reference=reference, reference_rewards=ref_rewards)
        print((r / "summary.md").read_text() if rows else f"no finished runs under {r}")


if __name__ == "__main__":
    main()
